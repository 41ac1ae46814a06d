"""Short runs of the four tactile application diagrams, asserting physical outcomes.

The grasp-and-lift, connector-pull and alignment numbers are predictions (nothing in the plant
is fitted to the thesis' results); these tests check the physics and the bookkeeping, and the
``slow`` ones run the reproductions the README quotes.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator

from ura.diagrams.app import collect_logs
from ura.diagrams.run import run_scenario
from ura.diagrams.scenario import load_scenario


def _run(builder, name: str, duration: float | None = None, **spec_overrides):
    sc = load_scenario(name)
    if spec_overrides:
        sc.app = dataclasses.replace(sc.app, **spec_overrides)
    app = builder(sc)
    if app.batches > 1:  # the runner runs every batch (AppDiagram.batches) and merges logs
        return run_scenario(sc, duration=duration, progress=False)["metrics"]
    sim = Simulator(app.diagram)
    sim.Initialize()
    sim.AdvanceTo(duration if duration is not None else sc.duration)
    return app.metrics(collect_logs(app, sim.get_context()))


def test_cable_alignment_true_pose_within_five_steps_pi_variant() -> None:
    """URA's ff_pi variant (named): aligned on the plant's true pose, pressure on target."""
    from ura.diagrams.tactile.alignment import build_cable_alignment_diagram

    m = _run(build_cable_alignment_diagram, "cable_alignment", alignment_trials=1,
             pressure_loop="ff_pi")
    assert len(m["trials"]) == 2  # R = 2 mm and 3 mm (thesis)
    assert m["all_true_aligned"] and m["success_basis"].startswith("true_aligned")
    for t in m["trials"]:
        assert abs(t["true_initial_angle_deg"]) > 5 or abs(t["true_initial_offset_mm"]) > 0.5
        assert t["aligned"] and t["corrective_steps"] <= 5
        assert abs(t["true_final_angle_deg"]) <= 2.0 and abs(t["true_final_offset_mm"]) <= 0.5
        # the tactile line fit sees the true pose to within a quarter of the tolerances
        # (taxel pitch 3.55 mm, noise): otherwise "aligned" would not mean aligned
        assert abs(t["estimate_minus_true_abs_angle_deg"]) < 0.5
        assert abs(t["estimate_minus_true_abs_offset_mm"]) < 0.125
        # the integral term removes the steady error: the first close's ~30 % error decays
        # with tau = Ti (1 + kp S) / (kp S) = 0.3 s (Ti 0.1 s, kp S 0.5); the scenario's 3 s
        # leave >= 1 s of hold after one corrective step: ~1 % left, 5 % with noise margin
        assert t["pressure_error_rel"] < 0.05


def test_lift_object_chain_carries_the_drawn_mass_and_distributions() -> None:
    from ura.systems.tactile.lift_objects import LIFT_OBJECTS, lift_object_sdf

    rng = np.random.default_rng(3)
    for name, spec in LIFT_OBJECTS.items():
        draws = [spec.draw(rng) for _ in range(200)]
        L = np.array([d.length for d in draws])
        assert spec.length_range[0] <= L.min() and L.max() <= spec.length_range[1]
        mu = np.array([d.mu for d in draws])
        assert spec.mu_range[0] <= mu.min() and mu.max() <= spec.mu_range[1]
        nominal = spec.nominal()
        # the nominal object is the mean of the distributions (200 draws: within 4 sigma)
        assert np.mean(L) == pytest.approx(nominal.length,
                                           abs=4 * np.ptp(spec.length_range) / math.sqrt(12 * 200))
        d = draws[0]
        plant = MultibodyPlant(0.0)
        Parser(plant).AddModelsFromString(lift_object_sdf(spec, d, 0.5, 3), "sdf")
        plant.Finalize()
        total = sum(plant.get_body(b).default_mass() for b in plant.GetBodyIndices(
            plant.GetModelInstanceByName(name)))
        # the whole drawn length hangs from the grasp: mass to the SDF's 9 printed digits
        assert total == pytest.approx(d.mass, rel=1e-6)
        assert plant.num_actuators() == 0  # chain joints are passive (effort 0)
        assert plant.num_positions() == 7 + (0 if spec.rigid else 6)


def test_grasp_and_lift_small_run_reports_both_levels() -> None:
    """One drawn object per kind, both levels: the bookkeeping of the Table 1.3 reproduction
    and the plant's physics (an object held with its true Eq. 1.21 force plus 20 % margin does
    not slip: hydroelastic Coulomb friction, not Eq. 1.21, decides)."""
    from ura.diagrams.tactile.grasp import THESIS_TABLE_1_3, build_grasp_and_lift_diagram

    m = _run(build_grasp_and_lift_diagram, "grasp_and_lift", lift_trials=1,
             objects=["cable_r2", "al_tube"])
    assert m["pressure_loop"] == "ff_p" and m["all_finished"]
    assert len(m["trials"]) == 4
    for row in m["table_1_3"]:
        for key, th in zip(("P_mean", "P_mean+10%"), THESIS_TABLE_1_3[row["object"]],
                           strict=True):
            assert row[f"{key}_trials"] == 1 and row[f"{key}_thesis"] == th
            lo, hi = row[f"{key}_ci95"]
            assert 0.0 <= lo <= row[key] <= hi <= 100.0
    for t in m["trials"]:
        assert t["finished"] and math.isfinite(t["max_slip_mm"])
        if t["F_achieved_N"] >= 1.2 * t["F_min_eq121_true_N"]:
            assert t["success"] and t["max_slip_mm"] < 1.0
        # P_mean + 10 % commands more force than P_mean for the same drawn object
    by = {(t["object"], t["margin"]): t for t in m["trials"]}
    for obj in ("cable_r2", "al_tube"):
        assert by[(obj, 0.1)]["F_target_N"] > by[(obj, 0.0)]["F_target_N"]


def test_grasp_and_lift_batches_compute_what_one_diagram_does(monkeypatch) -> None:
    """A reproduction larger than CELLS_PER_BATCH runs as batches of their own plants (Build
    cost): with 2 cells per batch, 4 cells give the per-trial results of one 4-cell diagram
    (the cells never interact; seeds are global cell indices). Forces and slips agree to the
    discrete contact solver's tolerance, not bit for bit: its convergence is judged over the
    whole plant (all its cells' contacts at once), so the same cell converges to a slightly
    different iterate in a 2-cell and in a 4-cell plant (measured: 6e-5 relative)."""
    import ura.diagrams.tactile.grasp as grasp

    overrides = dict(lift_trials=1, objects=["cable_r2", "al_tube"])
    whole = _run(grasp.build_grasp_and_lift_diagram, "grasp_and_lift", **overrides)
    monkeypatch.setattr(grasp, "CELLS_PER_BATCH", 2)
    sc = load_scenario("grasp_and_lift")
    sc.app = dataclasses.replace(sc.app, **overrides)
    assert grasp.build_grasp_and_lift_diagram(sc).batches == 2
    batched = run_scenario(sc, progress=False)
    assert batched["batches"] == {"count": 2, "run": 2}
    rows = batched["metrics"]["trials"]
    assert len(rows) == len(whole["trials"]) == 4
    for a, b in zip(rows, whole["trials"], strict=True):
        assert (a["object"], a["margin"], a["success"]) == (b["object"], b["margin"],
                                                            b["success"])
        assert a["F_achieved_N"] == pytest.approx(b["F_achieved_N"], rel=2e-3)
        assert a["max_slip_mm"] == pytest.approx(b["max_slip_mm"], rel=2e-2, abs=0.01)


@pytest.mark.slow
def test_grasp_and_lift_table_1_3_reproduction() -> None:
    """The README's reproduction: 20 seeded trials per object and level (160 cells)."""
    from ura.diagrams.tactile.grasp import build_grasp_and_lift_diagram

    m = _run(build_grasp_and_lift_diagram, "grasp_and_lift")
    assert m["all_finished"] and m["trials_per_level"] >= 20
    for row in m["table_1_3"]:
        for key in ("P_mean", "P_mean+10%"):
            assert row[f"{key}_trials"] >= 20 and 0.0 <= row[key] <= 100.0
    # every slip the plant produced came with an achieved force below the true Eq. 1.21
    # requirement (friction decides, and the 1 mm criterion does not fire on creep)
    for t in m["trials"]:
        if not t["success"]:
            assert t["F_achieved_N"] < 1.2 * t["F_min_eq121_true_N"]


@pytest.mark.slow
def test_tactile_calibration_is_physical_and_closed_form_not_worse() -> None:
    from ura.diagrams.tactile import build_tactile_calibration_diagram

    m = _run(build_tactile_calibration_diagram, "tactile_calibration", bo_calls=15)
    for r in m["radii"].values():
        assert r["E_cable"] > r["E_sili"]
        assert r["identified_residual"] <= r["bo_residual"] * 1.05


@pytest.mark.slow
def test_connector_pull_stop_force_is_the_shear_model_prediction() -> None:
    from ura.diagrams.tactile import build_connector_pull_diagram

    m = _run(build_connector_pull_diagram, "connector_pull")
    assert m["stopped_by_indicator"] and m["below_slip_limit"]
    # the clamp regulated on the tactile estimate: at the end of the clamp it reads the
    # target (2 um steps of the finger at 500 Hz frames, +10 %); during the pull the normal
    # force rises with the held finger position (15.7 -> 17.8 N true) and the estimate,
    # through the inverse readout map, follows the true force within 5 %
    assert m["clamp_estimated_normal_force_N"] == pytest.approx(m["clamp_force_target_N"],
                                                                rel=0.1)
    assert m["estimated_normal_force_N"] == pytest.approx(m["normal_force_N"], rel=0.05)
    # the simulated stop follows the pad's shear stiffness: within 35 % of the static 2 k u_th
    # (the taxel map resolves the 0.2 mm shift only partly; the latch adds its damping)
    assert m["pull_force_at_stop_N"] == pytest.approx(m["predicted_stop_force_static_N"],
                                                      rel=0.35)
    sm = m["shear_model"]
    assert sm["contact"]["k_shear_N_per_m"] < sm["spread"]["k_shear_N_per_m"] \
        < sm["pad"]["k_shear_N_per_m"]


def test_connector_clamp_true_force_is_the_target() -> None:
    """The clamp regulates on the tactile Eq. 1.2 estimate; with the readout that inverts
    the sensor model (READOUT_PRESSURE_MAP "inverse": crosstalk and saturating transfer) the
    plant's TRUE normal force at the end of the clamp is the 15 N target within 10 %: the
    squeeze stops when the estimate reaches the target, the 0.1 s settle at 2 um steps of
    the fingers overshoots it by a few %, the estimate reads the true force within ~1 %
    (with the datasheet "linear" map the true force was 31.9 N)."""
    from ura.diagrams.tactile import build_connector_pull_diagram

    m = _run(build_connector_pull_diagram, "connector_pull", 2.5)
    assert m["clamped"]
    assert m["clamp_true_normal_force_N"] == pytest.approx(m["clamp_force_target_N"], rel=0.1)
    assert m["clamp_estimated_normal_force_N"] == pytest.approx(
        m["clamp_true_normal_force_N"], rel=0.05)


@pytest.mark.parametrize("mu", [0.05, 0.8])
def test_bench_grasp_slips_exactly_when_friction_is_short(mu: float) -> None:
    """The plant, not Eq. 1.21, decides a grasp: a 30 g tube squeezed by the two pads holds
    when 2 mu F_n well exceeds its weight and slides down (more than the 1 mm criterion in
    0.5 s) when it falls well short (hydroelastic pads, Drake's friction combination through
    ``object_mu_for``)."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from ura.diagrams.tactile.apps import _wrist_feedforward
    from ura.diagrams.tactile.bench import X_W_object, build_bench
    from ura.diagrams.tactile.grasp import _z_index, object_mu_for
    from ura.systems.tactile.lift_objects import LIFT_OBJECTS, DrawnObject, lift_object_sdf

    spec = LIFT_OBJECTS["al_tube"]
    obj = DrawnObject("al_tube", 0.3, 0.1, mu, math.inf)  # 30 g, rigid
    sc = load_scenario("grasp_and_lift")
    b = DiagramBuilder()

    def place(plant, objects) -> None:
        plant.SetDefaultFloatingBaseBodyPose(
            plant.GetBodyByName("al_tube", objects[0]["al_tube"]), X_W_object(0))

    bench = build_bench(b, sc, 1, [[("al_tube", lift_object_sdf(spec, obj, object_mu_for(mu)),
                                     None)]], q_fingers0=[spec.radius - 0.1e-3],
                        pre_finalize=place, sensor_rate_hz=100.0)
    _wrist_feedforward(b, bench)
    cell = bench.cells[0]
    for inst, v in ((cell.wrist, np.zeros(6)),
                    (cell.gripper, [spec.radius - 0.1e-3] * 2 + [0.0, 0.0])):
        src = b.AddSystem(ConstantVectorSource(np.asarray(v, float)))
        b.Connect(src.get_output_port(), bench.plant.get_desired_state_input_port(inst))
    diagram = b.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    plant_ctx = bench.plant.GetMyContextFromRoot(ctx)
    inst = cell.objects["al_tube"]
    iz = _z_index(bench.plant, inst, bench.plant.GetBodyByName("al_tube", inst))
    z0 = bench.plant.GetPositions(plant_ctx, inst)[iz]
    sim.AdvanceTo(0.5)
    F = float(cell.sampler.GetOutputPort("normal_force").Eval(
        cell.sampler.GetMyContextFromRoot(ctx))[0])
    drop = z0 - bench.plant.GetPositions(plant_ctx, inst)[iz]
    capacity = 2 * mu * F / (obj.mass * 9.81)
    # the two cases sit far from the boundary (capacity < 0.5 or > 2): no knife-edge tolerance
    assert capacity < 0.5 or capacity > 2.0
    if capacity > 2.0:
        assert drop < 0.2e-3  # held (regularised-friction creep only)
    else:
        # slides down between the pads; Drake's regularised (SAP) friction makes a light
        # object creep (~4 mm/s here) rather than fall freely, which the 1 mm slip criterion
        # of grasp_and_lift counts as the failure it is
        assert drop > 1e-3


def _hold_run(loop: str):
    """R = 2 and 3 mm cables (the first seeded draw of each) at the P_mean target: per cell
    (true hold force [N], hold pressure [Pa], the controller's final TaskState)."""
    from ura.diagrams.tactile.alignment import DONE, HOLD
    from ura.diagrams.tactile.grasp import build_grasp_and_lift_diagram

    sc = load_scenario("grasp_and_lift")
    sc.app = dataclasses.replace(sc.app, lift_trials=1, force_margins=[0.0],
                                        objects=["cable_r2", "cable_r3"], pressure_loop=loop)
    app = build_grasp_and_lift_diagram(sc)
    sim = Simulator(app.diagram)
    sim.Initialize()
    sim.AdvanceTo(sc.duration)
    data = collect_logs(app, sim.get_context())
    out = []
    for k in range(2):
        held = np.isin(data[f"task_{k}"][:, 0], (HOLD, DONE))  # the final hold
        ctrl = app.controllers[f"cell{k}"]
        st = ctrl.task_state(ctrl.GetMyContextFromRoot(sim.get_context()))
        out.append((float(np.mean(data[f"F_n_{k}"][held, 0])),
                    float(np.nanmean(data[f"task_{k}"][held, 2])), st, ctrl.task))
    return out


# Calibration tolerance of the true force (both loops): the Hertz model (Eq. 1.17-1.20,
# F ~ (p / beta)^2) is re-fitted per trial on the 10-15 probe samples of the holding range
# (F_ref <= max(3 F_target, 0.25 N)), whose reference force carries the scenario's 0.1 N
# F/T noise, while the Eq. 1.5 feature grows ~F^0.8, not F^0.5: at the holding point the
# model reads the true force to within 12-26 % in the reduced Table 1.3 run (16 + 16 cable
# trials); 35 % bounds that with a margin.
CALIBRATION_TOL = 0.35


def test_pi_loop_reaches_its_target_force_r2_r3() -> None:
    """URA's ff_pi option: the integral term removes the pressure error (within 5 %: one
    taxel noise std over the active set, and the 0.5 mm anti-windup bound never binds), so
    the TRUE hold force is the target within the calibration tolerance."""
    for F_true, p_hold, st, task in _hold_run("ff_pi"):
        assert p_hold == pytest.approx(st.p_d, rel=0.05)
        assert F_true == pytest.approx(task.target_force, rel=CALIBRATION_TOL)


def _p_loop_steady_pressure(st, task, F: float, k_f: float) -> float:
    """[Pa] the ff + P loop's steady pressure: the root p of q_reg(p) = q_ff + kp (p - p_d)
    + F / k_f (the finger stands F / k_f open of its command; q_reg: the Fig. 1.26
    regressor, the plant's pressure -> measured position map)."""
    from scipy.optimize import brentq

    lo, hi = st.reg.p_range
    return float(brentq(lambda p: float(st.reg.predict(p)) - (
        st.q_ff + st.kp * (p - st.p_d) + F / k_f), lo, hi))


def test_p_loop_steady_error_is_the_predicted_one_r2_r3() -> None:
    """The thesis' ff + P loop (Fig. 1.25): the feedforward (Fig. 1.26 regressor on the
    MEASURED finger position) is exact up to the finger's own compliance: under the contact
    force F the simulated Hand-E finger (PD, FINGER_KP) stands F / k_f open of its command,
    a pressure error ~S F / k_f (S = |dp/dq| of the regressor); the P term (kp S =
    feedback_fraction = 0.5) removes only a third (``_p_loop_steady_pressure``). The final
    hold pressure matches that prediction within the regressor's fit residual (3 S rms) +
    5 % of p_d (taxel noise over the active set); the true force is the Hertz model's force
    at the held pressure within the calibration tolerance, and short of the target: ff_p
    reaches its target only up to this computed steady error (a finding about the thesis'
    loop on this plant, asserted, not hidden in a tolerance)."""
    from ura.diagrams.tactile.bench import FINGER_KP

    for F_true, p_hold, st, task in _hold_run("ff_p"):
        S = task.feedback_fraction / st.kp  # [Pa/m] |dp/dq| at the target
        p_ss = _p_loop_steady_pressure(st, task, F_true, FINGER_KP)
        assert p_ss < 0.9 * st.p_d  # the predicted steady error is real (> 10 %)
        assert p_hold == pytest.approx(p_ss, abs=3 * S * st.reg.rms + 0.05 * st.p_d)
        assert p_hold < 0.97 * st.p_d
        assert F_true == pytest.approx(float(st.model.force(p_hold)), rel=CALIBRATION_TOL)
        assert F_true < task.target_force
