"""Application ``dlo_stability``: Table 3.1 of the thesis (Sec. 3.1.3) and a Fig. 3.3-like plot.

The diagram is the "station" of this study: one :class:`~ura.systems.dlo.system.CableSystem`
(row 1's cable, anchored at one end, released horizontal) that the runner integrates with
Drake's default error-controlled RK3, its energy and points logged. The table itself is
computed when the metrics are asked for (:func:`ura.systems.dlo.table.table_3_1`): the five
rows with the thesis's explicit fixed step (semi-implicit Euler, numba) and with Drake's
implicit Euler on CableSystem, each for the run's simulated time. There is no robot and no
hardware backend.

The headline ``table_3_1`` is the physical cable (every explicit row stable). The two readings
that reproduce the thesis's pattern, each with one fitted number (:mod:`ura.systems.dlo.table`),
are reported beside it: ``table_3_1_fitted_length`` (semi-implicit Euler on the ~2 cm cable
whose length is fitted to the five outcomes) and ``table_3_1_forward_euler`` (forward Euler on
the physical cable with a chosen heavy damping, for ``forward_euler_horizon`` seconds).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.lcm import DrakeLcm
from pydrake.systems.framework import Diagram, DiagramBuilder

from ura.systems.dlo.model import CableParams
from ura.systems.dlo.system import Attachment, CableSystem
from ura.systems.dlo.table import (
    FITTED_LENGTH_NOTE,
    THESIS_ROWS,
    forward_euler_rows,
    initial_state,
    pattern_length_range,
    table_3_1,
)

from ..app import AppDiagram, Logs, add_logger
from ..scenario import Scenario, ScenarioError

__all__ = ["DloStation", "base_params", "build_dlo_stability_diagram", "plot_table"]


@dataclass
class DloStation:
    """The study's station handle (StationProtocol): the cable diagram, no plant."""

    diagram: Diagram
    backend: str = "simulation"
    plant: Any = None
    scene_graph: Any = None
    visualizer: Any = None
    hardware_ports: dict[str, object] = field(default_factory=dict)
    cable: CableSystem | None = None


def base_params(app: Any) -> CableParams:
    """The cable of the scenario's ``app`` section (row 1's E and n)."""
    row = THESIS_ROWS[0]
    return CableParams(length=app.length, radius=app.radius, density=app.density,
                       damping=app.damping, youngs_modulus=row.E_MPa * 1e6, n=row.n)


def _public(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: v for k, v in r.items() if not k.startswith("_")} for r in rows]


def _metrics(app: Any, cache: dict[str, Any], data: Logs) -> dict[str, Any]:
    base = base_params(app)
    t = data["time"]
    horizon = float(t[-1]) if t.size else 0.0
    if horizon <= 0:
        return {"table_3_1": []}
    rows = table_3_1(base, horizon, app.implicit_dt)
    cache["rows"] = rows
    e = data["energy"]
    mech = e[:, 0] + e[:, 1] + e[:, 2]
    out: dict[str, Any] = {
        "table_3_1": _public(rows),
        "horizon_s": horizon,
        "explicit_scheme": "semi-implicit Euler (v += dt a(x, v); x += dt v), fixed dt",
        "implicit_scheme": f"Drake implicit Euler, fixed {app.implicit_dt:g} s",
        "cable": {"length_m": base.length, "radius_m": base.radius,
                  "density_kg_m3": base.density, "damping_N_s_m": base.damping,
                  "mass_kg": base.total_mass},
        "rk3_row1_energy_rise_J": float(mech.max() - mech[0]),
        "rk3_row1_total_energy_drift_J": float(np.ptp(e[:, 4])),
    }
    lengths = pattern_length_range(base)
    out["pattern_length_range_m"] = None if lengths is None else [float(v) for v in lengths]
    if app.pattern_check and lengths is not None:
        L = float(np.sqrt(lengths[0] * lengths[1]))
        short = table_3_1(base.with_(length=L), horizon, implicit=False)  # explicit rows only
        cache["short"] = short
        out["table_3_1_fitted_length"] = {"value": L, "note": FITTED_LENGTH_NOTE,
                                          "range_m": out["pattern_length_range_m"],
                                          "rows": _public(short)}
    if app.forward_euler_horizon > 0:
        fe = forward_euler_rows(base, app.forward_euler_horizon, app.forward_euler_damping)
        cache["forward"] = fe
        out["table_3_1_forward_euler"] = {
            "scheme": "forward Euler (x += dt v; v += dt a(x, v)), fixed dt, physical cable",
            "damping_N_s_m": app.forward_euler_damping,
            "damping_per_mass_rate_1_s": app.forward_euler_damping / base.mass,
            "damping_note": "chosen (heavily damped), not in the thesis: a fit too",
            "horizon_s": app.forward_euler_horizon, "rows": _public(fe)}
    out["pattern_readings"] = _readings(out)
    return out


def _readings(out: dict[str, Any]) -> dict[str, str]:
    """Which reading reproduces the thesis's pattern, and at what cost (module docstring)."""
    def match(key: str) -> bool | None:
        rows = out.get(key, {}).get("rows") if key in out else None
        return None if not rows else all(r["explicit_stable"] == r["thesis_stable"]
                                         for r in rows)

    return {
        "physical_semi_implicit": "every row stable (bound >= 0.19 ms >> 5 us): row 4 differs",
        "fitted_length_semi_implicit": (
            f"pattern reproduced: {match('table_3_1_fitted_length')}; cost: the length is "
            "fitted to the 5 outcomes (L / d ~ 5), row 4 diverges in ~0.15 ms, not 0.4 s"),
        "forward_euler_physical": (
            f"pattern reproduced: {match('table_3_1_forward_euler')}; cost: k_d chosen "
            "(2000 x the air-like default), forward rather than semi-implicit Euler; row 4 "
            "saturates after ~0.5 s as the thesis's 0.4 s"),
    }


def plot_table(path: Path, rows: list[dict[str, Any]], title: str,
               short: list[dict[str, Any]] | None = None,
               forward: list[dict[str, Any]] | None = None) -> Path:
    """Per row: mechanical energy vs time (explicit, implicit) and the tip's x-z path (Fig.
    3.3-like); a third column with the explicit energy of the FITTED-length cable, a fourth with
    the forward-Euler reading's energy (physical cable, chosen k_d)."""
    import matplotlib.pyplot as plt

    cols = 2 + bool(short) + bool(forward)
    fig, axes = plt.subplots(len(rows), cols, figsize=(4.2 * cols, 2.3 * len(rows)),
                             squeeze=False)
    for i, r in enumerate(rows):
        ex, im = r["_explicit"], r["_implicit"]
        lab = f"E={r['E_MPa']:g} MPa, n={r['n']}, dt={r['dt_s']:g} s"
        ax = axes[i, 0]
        ax.plot(ex[:, 0], ex[:, 1:4].sum(axis=1), label="explicit")
        ax.plot(im[:, 0], im[:, 1:4].sum(axis=1), "--", label="implicit Euler")
        ax.set_ylabel("E_mech [J]")
        ax.set_title(lab + (" (thesis: unstable)" if not r["thesis_stable"] else ""), fontsize=8)
        ax.legend(fontsize=7)
        ax = axes[i, 1]
        ax.plot(ex[:, 5], ex[:, 7], label="explicit")
        ax.plot(im[:, 5], im[:, 7], "--", label="implicit")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_ylabel("tip z [m]")
        ax.set_title("tip path (x-z)", fontsize=8)
        if short:
            s = short[i]["_explicit"]
            ax = axes[i, 2]
            e = s[:, 1:4].sum(axis=1)
            ax.plot(s[:, 0], e - e[0])
            ax.set_yscale("symlog", linthresh=1e-6)
            state = "stable" if short[i]["explicit_stable"] else (
                f"unstable at {short[i]['explicit_seconds_to_instability']:g} s")
            ax.set_title(f"FITTED length: semi-implicit {state}", fontsize=8)
            ax.set_ylabel("E_mech - E_0 [J]")
            ax.locator_params(axis="x", nbins=4)
        if forward:
            s = forward[i]["_explicit"]
            ax = axes[i, -1]
            e = s[:, 1:4].sum(axis=1)
            ax.plot(s[:, 0], e - e[0])
            ax.set_yscale("symlog", linthresh=1e-4)
            state = "stable" if forward[i]["explicit_stable"] else (
                f"unstable at {forward[i]['explicit_seconds_to_instability']:g} s")
            ax.set_title(f"forward Euler, k_d chosen: {state}", fontsize=8)
            ax.set_ylabel("E_mech - E_0 [J]")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    axes[-1, 1].set_xlabel("tip x [m]")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def build_dlo_stability_diagram(scenario: Scenario, meshcat: Meshcat | None = None,
                                hardware: bool = False, lcm: DrakeLcm | str | None = None
                                ) -> AppDiagram:
    """The study's diagram (module docstring); refuses the hardware backend."""
    if hardware:
        raise ScenarioError(f"scenario '{scenario.name}': dlo_stability is a simulation study "
                            "(no hardware backend)")
    app = scenario.app
    base = base_params(app)
    x0, _, _ = initial_state(base)
    inner = DiagramBuilder()
    cable = inner.AddNamedSystem("cable", CableSystem(base, x0, [Attachment(0, None,
                                                                            tuple(x0[0]))]))
    for name in ("points", "energy"):
        inner.ExportOutput(cable.GetOutputPort(name), name)
    station_diagram = inner.Build()
    station_diagram.set_name("dlo_station")
    builder = DiagramBuilder()
    builder.AddSystem(station_diagram)
    loggers = {name: add_logger(builder, station_diagram.GetOutputPort(name), name,
                                scenario.log_period) for name in ("energy", "points")}
    cache: dict[str, Any] = {}

    def plot(path: Path, data: Logs, title: str) -> Path:
        if "rows" not in cache:
            _metrics(app, cache, data)
        return plot_table(path, cache["rows"], title, cache.get("short"), cache.get("forward"))

    return AppDiagram(diagram=builder.Build(), station=DloStation(station_diagram, cable=cable),
                      loggers=loggers, metrics=lambda data: _metrics(app, cache, data),
                      plot=plot)
