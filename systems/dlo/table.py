"""Table 3.1 of the thesis (Sec. 3.1.3): five (E, n, dt) rows, explicit vs implicit outcome.

Set-up of every row (stated; the thesis gives E, n and dt only): the cable of
:class:`~.model.CableParams` (defaults: the thesis's Table 1.3 cable ``cable_r2``, 0.9 m,
radius 2 mm, 4.1e3 kg/m^3; k_d = 1e-3 N s/m: a light air-like damping, k_d / m = 0.22 1/s),
one end anchored 1 m above the origin (spring-damper attachment), released from rest lying
horizontal: it swings down like Fig. 3.3's cable. Explicit: the semi-implicit Euler step dt of
the row (:func:`~.stability.simulate_explicit`, its instability criterion). Implicit: Drake's
implicit Euler integrator on :class:`~.system.CableSystem` at a fixed 1 ms step (A-stable:
stable for every row; "stable" there means finite, segment stretch < 2 and mechanical energy
never above its initial value, the same criterion).

The headline table is the physical 0.9 m cable: there the semi-implicit bound (0.19-0.92 ms)
is far above the thesis's 5 us steps, so every explicit row is stable (row 4 differs from the
thesis). Two readings reproduce the thesis's pattern (rows 1-3, 5 stable, row 4 unstable at
~0.4 s), each at a cost, each with one FITTED number:

* FITTED LENGTH (semi-implicit Euler): :func:`pattern_length_range` picks the cable length
  (~2 cm) from the five outcomes, one free parameter fitted to five yes/no results, not a
  prediction. The cost: that "cable" has L / d = 5 and row 4 goes unstable in ~0.15 ms, not
  the thesis's 0.4 s.
* FORWARD EULER (:func:`forward_euler_rows`): on the physical cable, forward Euler grows each
  mode at ~(lambda dt - gamma) / 2 [1/s], so the damping decides. With k_d =
  :data:`FORWARD_EULER_DAMPING` = 2 N s/m per mass (k_d / m = 434 1/s: heavily damped; CHOSEN,
  the thesis states no damping value, so it is a fit too) the linearised rates are ~0, 0, 0,
  +48, 0 1/s: row 4 alone grows, saturating (stretch ~2-3 %) after ~0.5 s, as the thesis's
  0.4 s. The cost: a damping ~2000 x the air-like default, and forward Euler rather than the
  semi-implicit step of the engines the thesis uses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .model import CableParams, straight_cable
from .stability import ExplicitRun, explicit_step_bound, simulate_explicit, step_growth_rate

__all__ = ["TableRow", "THESIS_ROWS", "FORWARD_EULER_DAMPING", "FITTED_LENGTH_NOTE", "row_params",
           "initial_state", "explicit_row", "implicit_run", "pattern_length_range",
           "fitted_length", "forward_euler_rows", "table_3_1"]


@dataclass(frozen=True)
class TableRow:
    """One row of Table 3.1: E [MPa], n, dt [s], the thesis's outcome and seconds to
    instability (None: infinite)."""

    E_MPa: float
    n: int
    dt_s: float
    thesis_stable: bool
    thesis_seconds: float | None


THESIS_ROWS: tuple[TableRow, ...] = (
    TableRow(12.6, 10, 5e-6, True, None),
    TableRow(526.0, 10, 5e-6, True, None),
    TableRow(1002.0, 6, 5e-6, True, None),
    TableRow(1002.6, 10, 5e-6, False, 0.4),
    TableRow(1002.6, 10, 1e-7, True, None),
)
ANCHOR = np.array([0.0, 0.0, 1.0])  # [m]
# k_d [N s/m] per mass of the forward-Euler reading: chosen (heavily damped), not in the thesis
FORWARD_EULER_DAMPING = 2.0
FITTED_LENGTH_NOTE = ("fitted to the thesis's outcomes, not a prediction: the one cable length "
                      "(geometric mean of pattern_length_range) for which the semi-implicit "
                      "step bound gives the five yes/no outcomes of Table 3.1; at L / d ~ 5 row "
                      "4 diverges in ~0.15 ms, not the thesis's 0.4 s")


def row_params(base: CableParams, row: TableRow) -> CableParams:
    """``base`` with the row's Young's modulus and discretisation."""
    return base.with_(youngs_modulus=row.E_MPa * 1e6, n=row.n)


def initial_state(p: CableParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x0 (n, 3) [m], v0 (n, 3) [m/s], anchored node indices): horizontal from ANCHOR, at
    rest, node 0 anchored."""
    x0 = straight_cable(p, ANCHOR, [1.0, 0.0, 0.0])
    return x0, np.zeros_like(x0), np.array([0], np.int64)


def explicit_row(base: CableParams, row: TableRow, horizon: float,
                 record_dt: float = 2e-4) -> ExplicitRun:
    """The row with the semi-implicit Euler step ``row.dt_s`` for ``horizon`` [s]."""
    p = row_params(base, row)
    x0, v0, idx = initial_state(p)
    return simulate_explicit(p, x0, v0, row.dt_s, horizon, idx, record_dt=record_dt)


def implicit_run(p: CableParams, horizon: float, dt: float = 1e-3,
                 scheme: str = "implicit_euler", log_dt: float = 1e-3) -> dict[str, Any]:
    """Drake ``scheme`` (fixed step ``dt`` [s]) on CableSystem from :func:`initial_state`;
    returns {"stable", "records" (R, 8) like ExplicitRun's}."""
    from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import VectorLogSink

    from .system import Attachment, CableSystem

    x0, _, _ = initial_state(p)
    builder = DiagramBuilder()
    cable = builder.AddSystem(CableSystem(p, x0, [Attachment(0, None, tuple(x0[0]))]))
    e_log = builder.AddSystem(VectorLogSink(5, log_dt))
    x_log = builder.AddSystem(VectorLogSink(3 * p.n, log_dt))
    builder.Connect(cable.GetOutputPort("energy"), e_log.get_input_port())
    builder.Connect(cable.GetOutputPort("points"), x_log.get_input_port())
    sim = Simulator(builder.Build())
    integ = ResetIntegratorFromFlags(sim, scheme, dt)
    integ.set_fixed_step_mode(True)
    ok = True
    try:
        sim.AdvanceTo(horizon)
    except RuntimeError:  # Newton failure / non-finite state
        ok = False
    ctx = sim.get_context()
    e_entry, x_entry = e_log.FindLog(ctx), x_log.FindLog(ctx)
    e, pts = e_entry.data().T, x_entry.data().T
    t = e_entry.sample_times()
    rec = np.c_[t, e[:, :4], pts[:, -3:]] if len(t) else np.zeros((0, 8))
    mech = e[:, 0] + e[:, 1] + e[:, 2] if len(t) else np.zeros(0)
    pts3 = pts.reshape(len(t), p.n, 3)
    stretch = (np.linalg.norm(np.diff(pts3, axis=1), axis=2).max() / p.segment_length
               if len(t) else 0.0)
    scale = p.total_mass * p.gravity * p.length
    stable = bool(ok and np.all(np.isfinite(rec)) and stretch < 2.0
                  and float(mech.max() - mech[0]) < 0.01 * scale)
    return {"stable": stable, "records": rec}


def _critical_length(base: CableParams, row: TableRow) -> float:
    """The cable length [m] whose explicit step bound equals ``row.dt_s`` (bisection in log
    length; the bound grows with the length, as l0 sqrt(rho / E))."""
    lo, hi = 1e-4, 10.0

    def margin(L: float) -> float:
        p = row_params(base, row).with_(length=L)
        return explicit_step_bound(p, initial_state(p)[0], np.array([0])) - row.dt_s

    for _ in range(30):  # log(1e5) / 2^30: far below the bound's 1 %
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if margin(mid) < 0 else (lo, mid)
    return math.sqrt(lo * hi)


def pattern_length_range(base: CableParams, rows: tuple[TableRow, ...] = THESIS_ROWS
                         ) -> tuple[float, float] | None:
    """(L_min, L_max) [m] for which the bound predicts every row's thesis outcome (stable rows
    need L above their critical length, unstable ones below), or None if no length does."""
    crit = [(_critical_length(base, r), r.thesis_stable) for r in rows]
    lo = max((c for c, s in crit if s), default=0.0)
    hi = min((c for c, s in crit if not s), default=math.inf)
    return (lo, hi) if lo < hi else None


def fitted_length(base: CableParams) -> float | None:
    """The FITTED cable length [m] (geometric mean of :func:`pattern_length_range`, None if
    empty): fitted to the thesis's five outcomes, not a prediction (module docstring)."""
    lengths = pattern_length_range(base)
    return None if lengths is None else float(math.sqrt(lengths[0] * lengths[1]))


def forward_euler_rows(base: CableParams, horizon: float,
                       damping: float = FORWARD_EULER_DAMPING,
                       rows: tuple[TableRow, ...] = THESIS_ROWS) -> list[dict[str, Any]]:
    """The rival reading (module docstring): every row with FORWARD Euler at the row's dt on
    ``base`` with k_d = ``damping`` [N s/m] per mass, for ``horizon`` [s] (row 5: horizon /
    1e-7 steps, ~12 s of wall time per simulated second); per row the linearised growth rate
    [1/s] (:func:`~.stability.step_growth_rate`), the simulated outcome (energy criterion of
    :func:`~.stability.simulate_explicit`) and the records (``_explicit``)."""
    out = []
    for row in rows:
        p = row_params(base.with_(damping=damping), row)
        x0, v0, idx = initial_state(p)
        growth = step_growth_rate(p, x0, idx, row.dt_s, "forward")
        run = simulate_explicit(p, x0, v0, row.dt_s, horizon, idx,
                                record_dt=max(row.dt_s, 1e-3), scheme="forward")
        out.append({
            "E_MPa": row.E_MPa, "n": row.n, "dt_s": row.dt_s,
            "explicit_stable": run.stable,
            "explicit_seconds_to_instability": run.seconds_to_instability,
            "thesis_stable": row.thesis_stable,
            "thesis_seconds_to_instability": row.thesis_seconds,
            "growth_rate_per_s": float(growth),
            # fewer than one e-fold over the horizon: the linearisation says it stays put
            "predicted_stable": bool(growth * horizon < 1.0),
            "_explicit": run.records,
        })
    return out


def table_3_1(base: CableParams, horizon: float, implicit_dt: float = 1e-3,
              rows: tuple[TableRow, ...] = THESIS_ROWS, implicit: bool = True
              ) -> list[dict[str, Any]]:
    """One entry per row: the JSON keys of ``ura sim dlo_stability`` plus the step bound and
    the records (``_explicit`` / ``_implicit``, (R, 8) arrays, for the figure). ``implicit``
    False: no implicit run (``implicit_stable`` None, ``_implicit`` empty)."""
    out = []
    for row in rows:
        p = row_params(base, row)
        x0, _, idx = initial_state(p)
        bound = explicit_step_bound(p, x0, idx)
        # a row the bound says diverges is recorded every 10 steps (it blows up in ~1 ms)
        ex = explicit_row(base, row, horizon, 2e-4 if row.dt_s < bound else 10 * row.dt_s)
        im = (implicit_run(p, horizon, implicit_dt) if implicit
              else {"stable": None, "records": np.zeros((0, 8))})
        out.append({
            "E_MPa": row.E_MPa, "n": row.n, "dt_s": row.dt_s,
            "explicit_stable": ex.stable,
            "explicit_seconds_to_instability": ex.seconds_to_instability,
            "implicit_stable": None if im["stable"] is None else bool(im["stable"]),
            "thesis_stable": row.thesis_stable,
            "thesis_seconds_to_instability": row.thesis_seconds,
            "explicit_step_bound_s": float(bound),
            "predicted_stable": bool(row.dt_s < bound),
            "_explicit": ex.records, "_implicit": im["records"],
        })
    return out
