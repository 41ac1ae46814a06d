"""Table 3.1 rows and the stability-aware domain randomisation (thesis Sec. 3.1.2-3.1.3)."""

from __future__ import annotations

import numpy as np
import pytest

from ura.systems.dlo.model import CableParams
from ura.systems.dlo.randomization import RANGES, choose_step, evaluate, sample_params
from ura.systems.dlo.stability import explicit_step_bound, simulate_explicit, step_growth_rate
from ura.systems.dlo.table import (
    FORWARD_EULER_DAMPING,
    THESIS_ROWS,
    explicit_row,
    fitted_length,
    implicit_run,
    initial_state,
    pattern_length_range,
    row_params,
)

BASE = CableParams()  # Table 1.3 cable_r2, 0.9 m (systems/dlo/table.py states why)


def test_physical_cable_is_far_inside_the_bound_on_every_row() -> None:
    """URA's prediction for the 0.9 m cable: every row's explicit bound (>= 0.19 ms) is ~40x
    the thesis's 5 us step, so every explicit row is stable (row 4 differs from the thesis);
    checked by simulating row 4 (0.05 s: a violated bound diverges within ~1 ms)."""
    for row in THESIS_ROWS:
        p = row_params(BASE, row)
        assert explicit_step_bound(p, initial_state(p)[0], np.array([0])) > 30 * row.dt_s
    assert explicit_row(BASE, THESIS_ROWS[3], 0.05).stable


def test_pattern_length_reproduces_the_thesis_pattern() -> None:
    """At the FITTED cable length (inside pattern_length_range: fitted to the five outcomes,
    not a prediction) the simulated explicit rows follow the thesis: rows 1-3 stable, row 4
    unstable (row 5 at 1e-7 s: bound 43x the step, not simulated here: 5e5 steps)."""
    lo, hi = pattern_length_range(BASE)
    assert 0.01 < lo < hi < 0.03
    assert lo < fitted_length(BASE) < hi
    short = BASE.with_(length=fitted_length(BASE))
    outcome = [explicit_row(short, row, 0.02).stable for row in THESIS_ROWS[:4]]
    assert outcome == [True, True, True, False]


def test_forward_euler_reading_growth_rates_follow_the_damping() -> None:
    """Forward Euler on the physical cable: linearised growth ~(lambda dt - gamma) / 2, so with
    the air-like k_d = 1e-3 N s/m rows 1-4 all grow; with the chosen k_d = 2 N s/m only row 4
    does (reviewer: 0, 0, 0, +48, 0 1/s). The semi-implicit step never grows at these dt."""
    def rates(base: CableParams, scheme: str) -> list[float]:
        out = []
        for r in THESIS_ROWS:
            p = row_params(base, r)
            out.append(step_growth_rate(p, initial_state(p)[0], np.array([0]), r.dt_s, scheme))
        return out

    light = rates(BASE, "forward")
    assert all(g > 1.0 for g in light[:4]), light
    heavy = rates(BASE.with_(damping=FORWARD_EULER_DAMPING), "forward")
    assert heavy[3] == pytest.approx(48.3, rel=0.05), heavy
    assert all(g < 0.1 for i, g in enumerate(heavy) if i != 3), heavy  # < 0.1 e-fold in 1 s
    semi = rates(BASE, "semi_implicit")
    assert max(semi) < 1e-3, semi


def test_energy_criterion_catches_forward_eulers_saturating_row_4() -> None:
    """Forward Euler, row 4, k_d = 2 N s/m: the axial modes grow at +48 1/s until the springs'
    nonlinearity caps them (stretch of a few %, never the 2x stretch criterion). The energy
    criterion flags it at ~0.5 s (thesis: 0.4 s); with the energy criterion switched off the
    run stays finite and under the stretch limit: the growth saturates, it does not explode."""
    p = row_params(BASE.with_(damping=FORWARD_EULER_DAMPING), THESIS_ROWS[3])
    x0, v0, idx = initial_state(p)
    caught = simulate_explicit(p, x0, v0, 5e-6, 1.0, idx, scheme="forward")
    assert not caught.stable and 0.3 < caught.seconds_to_instability < 0.7
    blind = simulate_explicit(p, x0, v0, 5e-6, 1.0, idx, energy_tol=np.inf, scheme="forward")
    assert blind.stable  # no blow-up: only the energy shows it
    mech = blind.records[:, 1:4].sum(axis=1)
    scale = p.total_mass * p.gravity * p.length
    assert mech.max() - mech[0] > 5.0 * scale  # saturated high-frequency energy >> M g L
    assert np.all(np.isfinite(blind.records))


@pytest.mark.parametrize("rule", [True, False])
def test_cable_resting_on_the_plate_settles_at_the_rules_step(rule: bool) -> None:
    """A cable lying on the plate (the env's: 0.6 m, E = 10 MPa), sliding at 2 cm/s, under
    Drake's semi-explicit Euler: at the rule's step (which includes the friction's damping
    mu g / v_eps) friction stops it and every velocity decays to ~0; at the old rule's step
    (the bound without the plate and with the former fixed c_a = 2 N s/m, 0.61 ms > 2 v_eps /
    (mu g) = 0.41 ms) the tangential velocity flips sign every step (+-1.1 mm/s), never stops."""
    from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator

    from ura.systems.dlo.model import straight_cable
    from ura.systems.dlo.system import CableSystem

    p = CableParams(length=0.6, plate_z=0.0, youngs_modulus=10e6)
    x0, _, idx = initial_state(p)
    choice = choose_step(p, dt_min=1e-4)
    assert choice.integrator == "explicit"
    old = p.with_(attachment_damping=2.0)
    dt = choice.dt if rule else min(1e-3, 0.5 * explicit_step_bound(old, x0, idx))
    assert (dt < 4.1e-4) is rule
    z = p.plate_z + p.radius - p.mass * p.gravity / p.contact_stiffness  # resting penetration
    x = straight_cable(p, [0.4, 0.0, z], [1.0, 0.0, 0.0])
    cable = CableSystem(p, x)
    sim = Simulator(cable)
    ctx = sim.get_mutable_context()
    v = np.zeros_like(x)
    v[:, 0] = 0.02
    cable.set_positions(ctx, x, v)
    ResetIntegratorFromFlags(sim, "semi_explicit_euler", dt)
    speeds = []
    for k in range(20):  # the last 20 steps of 0.3 s (friction stops 2 cm/s in ~4 ms)
        sim.AdvanceTo(0.3 + k * dt)
        speeds.append(np.abs(cable.GetOutputPort("velocities").Eval(ctx)).max())
    if rule:
        assert max(speeds) < 1e-6, max(speeds)  # settled (measured ~6e-14 m/s)
    else:
        assert min(speeds) > 5e-4, speeds  # the one-step flip (measured 1.1 mm/s)


@pytest.mark.parametrize("row", [THESIS_ROWS[0], THESIS_ROWS[3]])
def test_implicit_euler_is_stable_and_dissipative(row) -> None:
    """Drake's implicit Euler (1 ms fixed) on the stiffest and the softest rows: stable, the
    mechanical energy never above its start, the cable swings down."""
    p = row_params(BASE, row)
    run = implicit_run(p, 0.2)
    rec = run["records"]
    mech = rec[:, 1:4].sum(axis=1)
    assert run["stable"]
    assert np.all(np.diff(mech) <= 1e-9 * abs(mech[0]))  # monotone: implicit Euler dissipates
    assert rec[-1, 7] < rec[0, 7] - 0.1  # the tip fell


def test_samples_fill_the_stated_ranges_and_the_rules_step_is_stable() -> None:
    """200 draws: E, radius, k_d inside RANGES and spread over them (log-uniform E and k_d: both
    ends' decades reached; radius: both ends' 10 %), every n of 5-20 drawn. For 6 of them the
    simulated outcome: the rule's explicit step stable over >= 200 steps, 1.5x the bound not
    (the bound is where the outcome changes, not a number the rule merely halves)."""
    rng = np.random.default_rng(1)
    ps = [sample_params(rng, BASE) for _ in range(200)]
    for name, log in (("youngs_modulus", True), ("radius", False), ("damping", True)):
        lo, hi = RANGES[name]
        vals = np.array([getattr(p, name) for p in ps])
        assert lo <= vals.min() and vals.max() <= hi, name
        f = np.log if log else (lambda v: v)
        span = f(hi) - f(lo)
        assert f(vals.min()) < f(lo) + 0.1 * span and f(vals.max()) > f(hi) - 0.1 * span, name
    assert {p.n for p in ps} == set(range(RANGES["n"][0], RANGES["n"][1] + 1))
    checked = 0
    for k, p in enumerate(ps):
        c = choose_step(p)
        if c.integrator != "explicit" or c.dt < 5e-6:  # keep the test short
            continue
        x0, _, idx = initial_state(p)
        v0 = 1e-3 * np.random.default_rng(k).standard_normal(x0.shape)
        v0[idx] = 0.0
        horizon = max(0.02, 200 * c.dt)
        assert simulate_explicit(p, x0, v0, c.dt, horizon, idx).stable, p
        assert not simulate_explicit(p, x0, v0, 1.5 * c.bound, horizon, idx).stable, p
        checked += 1
        if checked == 6:
            break
    assert checked == 6


def test_randomisation_on_the_physical_cable_is_stable_with_both_steps() -> None:
    """The physical 0.9 m cable (the bench's headline): every sample's bound is >= 10x the
    thesis's 5 us step, so 20 samples over 0.05 s are stable with it and with the rule."""
    r = evaluate(BASE, samples=20, horizon=0.05)
    assert r["dr_bound_s_min_median_max"][0] > 10 * r["dr_thesis_step_s"]
    assert r["dr_unstable_fraction_thesis_step"] == 0  # a count: exact
    assert r["dr_unstable_fraction_rule"] == 0


def test_randomisation_rule_gives_no_unstable_sample() -> None:
    """On the FITTED-length cable (where the thesis's 5 us step fails for part of the
    samples) the thesis's step is unstable for a good share of 30 samples, URA's rule for
    none, and the bound predicts the simulated outcome; each run >= max(0.02 s, 200 steps)
    (implicit Euler at 1 ms: 0.2 s)."""
    r = evaluate(BASE.with_(length=fitted_length(BASE)), samples=30, horizon=0.02)
    assert r["dr_implicit_horizon_s"] >= 0.2
    assert r["dr_unstable_fraction_thesis_step"] > 0.2
    assert r["dr_unstable_fraction_rule"] == 0  # a count: exact
    assert abs(r["dr_unstable_fraction_thesis_step"]
               - r["dr_predicted_unstable_fraction_thesis_step"]) <= 0.05


@pytest.mark.slow
def test_randomisation_on_ray_gives_the_serial_results() -> None:
    """The DR sweep as Ray tasks (2 local CPUs) equals the serial one (seeded samples)."""
    pytest.importorskip("ray")
    base = BASE.with_(length=0.02)
    serial = evaluate(base, samples=12, horizon=0.002)
    distributed = evaluate(base, samples=12, horizon=0.002, workers=2)
    assert distributed.keys() == serial.keys()
    for key, value in serial.items():
        if isinstance(value, float) or (isinstance(value, list) and value
                                        and isinstance(value[0], float)):
            # the same float operations on another process: equal up to round-off
            assert distributed[key] == pytest.approx(value, rel=1e-9), key
        else:  # counts, sample numbers, settings: exact
            assert distributed[key] == value, key
    # fractions are counts / samples: compare the counts exactly
    for key in ("dr_unstable_fraction_thesis_step", "dr_unstable_fraction_rule",
                "dr_rule_implicit_fraction"):
        assert round(distributed[key] * 12) == round(serial[key] * 12), key
