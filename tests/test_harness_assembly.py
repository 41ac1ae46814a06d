"""The wire-harness application end to end (thesis Sec. 1.2.5): the plan executed on two UR5s
as one diagram, the connector pull stopped by the tactile indicator, the wires' seats checked
by the per-clip inspection and a caught wire re-pushed. The default run uses the first four
operations of the example (insert B6, route B6 through C1-C3, push C1, tape C2; ~45 s
simulated); the whole sequence is marked slow."""

from __future__ import annotations

import dataclasses as dc
import json

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from ura.diagrams.app import collect_logs
from ura.diagrams.applications import build_application
from ura.diagrams.cells.harness import EXAMPLE
from ura.diagrams.scenario import ScenarioError, load_scenario
from ura.systems.cells.harness_config import load_harness_config
from ura.systems.cells.harness_exec import TRANSFER_TIME, build_schedule
from ura.systems.cells.harness_plan import INDICATOR_STOP, PULL_SPEED, TRACK_LENGTH, plan_harness
from ura.systems.cells.harness_world import (
    F_GUIDE,
    FIN_ENGAGE,
    FIN_PASS,
    K_TACTILE,
    PAD_SHEAR,
    SLIP_FORCE,
    fin_force,
)


def _run(**app: object) -> tuple[dict, object, dict]:
    scenario = load_scenario("harness_assembly")
    scenario = dc.replace(scenario, app=dc.replace(scenario.app, **app))
    built = build_application(scenario)
    duration = built.extras["schedule"].t_final
    sim = Simulator(built.diagram)
    sim.AdvanceTo(duration)
    data = collect_logs(built, sim.get_context())
    return built.metrics(data), built, data


def test_tactile_stiffness_is_the_pad_shear_model_of_the_connector_bench() -> None:
    """K_TACTILE is derived, not chosen: 2 k_shear of PadShearModel with the connector_pull
    scenario's own inputs (the same pad, plug and clamp); 61.8 N/mm, 0.2 mm at 12.4 N."""
    from ura.diagrams.tactile.apps import _connector_checks

    scenario = load_scenario("connector_pull")
    bench = _connector_checks(scenario, scenario.app, 2.0e-3)  # what connector_pull builds
    assert PAD_SHEAR == bench  # the same inputs (dataclass fields)
    assert K_TACTILE == pytest.approx(2.0 * bench.stiffness(), rel=1e-12)
    assert INDICATOR_STOP * K_TACTILE == pytest.approx(bench.predicted_stop_force(
        INDICATOR_STOP), rel=1e-12)
    assert 60e3 < K_TACTILE < 64e3  # [N/m]: the documented 61.8 N/mm


def test_fin_model_predicts_which_holder_locks() -> None:
    """With the derived K the 10/11-pin fins (1 + 11 N) peak under the 0.2 mm indicator (no
    false stop) and the end stop passes it before the 30 N slip limit; the 6-pin fins (1 + 15
    N) pass it inside the fins: that pull stops before the connector locks (the prediction)."""
    s = np.linspace(0.0, TRACK_LENGTH + 0.01, 4001)
    for fin, locks in ((11.0, True), (15.0, False)):
        F = np.array([fin_force(v, fin) for v in s])
        before_end = s < TRACK_LENGTH
        assert F[before_end].max() == pytest.approx(F_GUIDE + fin, rel=0.01)
        s_stop = s[np.argmax(F / K_TACTILE > INDICATOR_STOP)]
        assert (s_stop > TRACK_LENGTH) == locks
        if locks:
            assert TRACK_LENGTH < s_stop < TRACK_LENGTH + 0.002
        assert fin_force(s_stop, fin) < SLIP_FORCE


def _stopped_pull(k_tactile: float, op: int) -> tuple[bool, float, float]:
    """The pull of insert ``op`` against HarnessWorld alone, stopped (held) as the executor
    does when the indicator passes 0.2 mm: (locked, force at the stop [N], depth [m])."""
    from ura.systems.cells.harness_world import HarnessWorld

    cfg = load_harness_config(EXAMPLE)
    plans = plan_harness(cfg)
    plan = plans[op]
    info = plan.info
    frames = {c: cfg.bench.matrix() @ f.matrix() for c, f in cfg.clips.items()}
    world = HarnessWorld(cfg, plans, frames, period=0.01, k_tactile=k_tactile)
    ctx = world.CreateDefaultContext()
    sim = Simulator(world, ctx)
    world.GetInputPort("auxiliary.tcp").FixValue(ctx, np.zeros(3))
    world.GetInputPort("auxiliary.tool_z").FixValue(ctx, np.array([0.0, 0.0, -1.0]))
    start = plan.trajectory.evaluate(np.array([info["pull_start_s"]])).p[0]
    d = np.asarray(info["pull_direction"])
    # from 2 mm before the fins engage (the guides' 1 N only before), 0.04 mm steps
    depths = np.arange(TRACK_LENGTH - 0.008, TRACK_LENGTH + 0.004, 4e-5)
    taus = info["pull_start_s"] + depths / PULL_SPEED
    for k, (depth, tau) in enumerate(zip(depths, taus, strict=True)):
        world.GetInputPort("manipulation.tcp").FixValue(ctx, start + depth * d)
        world.GetInputPort("active").FixValue(ctx, np.array([float(op), -1.0, tau]))
        sim.AdvanceTo(0.01 * (k + 1))
        if world.GetOutputPort("indicator").Eval(ctx)[0] > INDICATOR_STOP:
            break
    st = world.layout.insert(ctx.get_discrete_state(0).get_value(),
                             world.layout.inserts.index(op))
    return bool(st[3] > 0.5), float(st[1]), float(st[0])


def test_tactile_stiffness_sweep_predicts_when_the_6_pin_pull_locks() -> None:
    """K over the thesis's band (75-100 N/mm: 0.2 mm ~ 15-20 N): the 6-pin pull stops before
    locking for K < (F_g + 15 N) / 0.2 mm = 80 N/mm, locks above; the derived K (61.8 N/mm)
    stops it at ~12.4 N before locking, and still locks the 11-pin holder (1 + 11 N)."""
    sweep = {}
    for k_mm in np.arange(75.0, 100.1, 2.5):
        sweep[float(k_mm)] = _stopped_pull(k_mm * 1e3, 0)
    print("\nK [N/mm] -> (locked, force at stop [N], depth [mm]) of the 6-pin pull:")
    for k_mm, (locked, F, depth) in sweep.items():
        print(f"  {k_mm:6.1f}  {locked!s:5}  {F:6.2f}  {1e3 * depth:6.2f}")
    unlocked = [k for k, v in sweep.items() if not v[0]]
    locked = [k for k, v in sweep.items() if v[0]]
    assert unlocked == [75.0, 77.5]  # stops inside the fins (force rising to 16 N)
    assert locked and min(locked) <= 82.5 and all(k > max(unlocked) for k in locked)
    for k_mm in unlocked:  # it stopped at the threshold's force, inside the fins
        F = sweep[k_mm][1]
        # within one 0.04 mm step of the fins' 3.75 N/mm ramp over the threshold's force
        assert k_mm * 1e3 * INDICATOR_STOP < F < k_mm * 1e3 * INDICATOR_STOP + 0.16
        assert sweep[k_mm][2] < TRACK_LENGTH
    for k_mm in locked:  # through the fins, stopped on the end stop under the slip limit
        assert sweep[k_mm][2] > TRACK_LENGTH and sweep[k_mm][1] < SLIP_FORCE
    locked6, F6, _ = _stopped_pull(K_TACTILE, 0)
    assert not locked6 and F6 == pytest.approx(INDICATOR_STOP * K_TACTILE, abs=0.16)
    assert _stopped_pull(K_TACTILE, 4)[0]  # op 4: insert B11 into the 10/11-pin holder


def test_schedule_parks_one_arm_while_the_other_works() -> None:
    cfg = load_harness_config(EXAMPLE)
    plans = plan_harness(cfg)
    start = {"manipulation": (np.array([0.45, 0.12, 0.25]), np.array([0.0, 1.0, 0.0, 0.0])),
             "auxiliary": (np.array([0.62, -0.45, 0.25]), np.array([0.0, 1.0, 0.0, 0.0]))}
    sched = build_schedule(plans, start, {}, max_corrections=0)
    ops = [s for s in sched.segments if s.kind == "op"]
    assert [s.plan.index for s in ops] == list(range(len(plans)))
    for seg in ops:  # while an arm works, the other one is parked (no segment of its own)
        other = [s for s in sched.segments if s.arm != seg.arm and s.t0 < seg.t1 - 1e-9
                 and s.t1 > seg.t0 + 1e-9]
        assert not other
    parks = [s for s in sched.segments if s.kind == "transfer" and s.plan is None]
    # an arm switch parks the arm that worked; at the end the last one parks too
    arms = [p.arm for p in plans]
    switches = sum(a != b for a, b in zip(arms, arms[1:], strict=False))
    assert switches == 5 and len(parks) == switches + 1
    for s in parks:
        assert np.allclose(s.p1, start[s.arm][0])
    total = sum(p.tf - p.t0 for p in plans)
    assert sched.t_final == pytest.approx(total + TRANSFER_TIME * (len(plans) + len(parks))
                                          + 2 * 0.5, abs=1e-9)


def test_subset_with_a_caught_wire_is_inspected_and_re_pushed() -> None:
    """C2's retention tab catches the routed wires: the first inspection fails C2 only, the
    corrective push seats them, the final inspection passes every clip. The 6-pin pull stops
    on the indicator inside the fins, before locking, as the derived K predicts (12.4 N < 16
    N): that insert is reported failed and the run not completed."""
    m, app, data = _run(max_operations=4, unseated_clips=["C2"], max_corrections=1)
    ops = {o["index"]: o for o in m["operations"]}
    assert [o["op"] for o in m["operations"]] == ["insert", "route", "push", "tape"]
    assert all(o["outcome"] == "ok" for k, o in ops.items() if k > 0), ops
    ins = ops[0]
    assert ins["stopped_on_indicator"]
    assert ins["outcome"].startswith("failed: not locked"), ins
    # stopped inside the fins: over the 0.2 mm force, under the fins' 1 + 15 N; the overshoot
    # is the arm's lag behind its command at the pull speed (5 mm/s)
    assert INDICATOR_STOP * K_TACTILE < ins["peak_force_N"] < F_GUIDE + 15.0
    assert (TRACK_LENGTH - FIN_ENGAGE) * 1e3 < ins["pull_depth_mm"] < (TRACK_LENGTH
                                                                        - FIN_PASS) * 1e3
    assert m["tactile_indicator"]["stop_force_N"] == pytest.approx(
        INDICATOR_STOP * K_TACTILE, abs=0.01)
    stop = data["pull_stops"][-1][0]
    pull_start = app.extras["plans"][0].info["pull_start_s"]
    assert (stop - pull_start) * PULL_SPEED == pytest.approx(ins["pull_depth_mm"] * 1e-3,
                                                             abs=1.5e-3)
    clips = ops[1]["clips"]
    assert clips["C1"]["status"] == "seated" and clips["C3"]["status"] == "seated"
    assert clips["C2"]["status"] == "on_tab"
    for c in clips.values():  # the TCP passed every clip within a millimetre
        assert abs(c["y_mm"]) < 1.0 and abs(c["z_mm"]) < 1.0
    for o in ops.values():
        assert o["max_tracking_error_mm"] < 3.0
    assert ops[3]["gun_frame_error_mm"] < 1.0 and ops[3]["gun_axis_error_deg"] < 3.0
    insp = m["inspection"]
    assert insp["C2"]["first"] < 0.5 and insp["C1"]["first"] > 0.9 and insp["C3"]["first"] > 0.9
    assert m["corrective_pushes"] == ["C2"]
    assert all(v["final"] > 0.9 for v in insp.values()), insp
    assert m["clips_failed_final"] == []
    assert not m["completed"]  # the 6-pin connector is not locked
    assert "does not hold the harness" in m["aux_arm_role"]


def test_a_short_run_is_not_completed_and_bad_keys_are_named() -> None:
    scenario = load_scenario("harness_assembly")
    bad = dc.replace(scenario, app=dc.replace(scenario.app, unseated_clips=["C42"]))
    with pytest.raises(ScenarioError, match=r"app.unseated_clips: \['C42'\]"):
        build_application(bad)
    errors = dc.replace(scenario.app, manipulation="nobody", max_operations=-1).check(scenario)
    assert any("app.manipulation: 'nobody'" in e for e in errors)
    assert any("app.max_operations" in e for e in errors)
    short = dc.replace(scenario, app=dc.replace(scenario.app, max_operations=1))
    built = build_application(short)
    sim = Simulator(built.diagram)
    sim.AdvanceTo(3.0)
    m = built.metrics(collect_logs(built, sim.get_context()))
    assert m["operations"][0]["outcome"].startswith("failed: not run to its end")
    assert not m["completed"]
    json.dumps(m, allow_nan=False)  # strict JSON: no NaN for the ops not reached


def test_hardware_backend_is_refused_with_the_reason() -> None:
    """``ura hw harness_assembly`` is refused: the pull's stop indicator is modelled from the
    world's force (no tactile port), and the holder, wires and inspection are models."""
    from pydrake.lcm import DrakeLcm

    from ura.diagrams.scenario import APPLICATION_BACKENDS

    scenario = load_scenario("harness_assembly")
    assert APPLICATION_BACKENDS["harness_assembly"] == ("sim",)
    with pytest.raises(ScenarioError, match="simulation only: the connector pull stops on a "
                                            "tactile indicator that is modelled"):
        build_application(scenario, hardware=True, lcm=DrakeLcm("memq://"))


@pytest.mark.slow
def test_whole_example_harness_completes() -> None:
    """Every operation ok but the 6-pin insert, which the derived tactile K predicts to stop
    before locking (test_tactile_stiffness_sweep_predicts_when_the_6_pin_pull_locks)."""
    m, _, _ = _run()
    assert len(m["operations"]) == 12
    bad = [o for o in m["operations"] if o["outcome"] != "ok"]
    assert [(o["op"], o["branch"]) for o in bad] == [("insert", "B6")], bad
    assert bad[0]["outcome"].startswith("failed: not locked")
    assert m["corrective_pushes"] == [] and m["clips_failed_final"] == []
    assert not m["completed"]


def _world_run(tcp_path, active, unseated=(), offsets=None):
    """Drive HarnessWorld alone: (K, 3) manipulation TCPs with the (3,) ``active`` vector;
    ``offsets``: clip -> (3,) world displacement [m] of its actual frame."""
    from ura.systems.cells.harness_world import HarnessWorld

    cfg = load_harness_config(EXAMPLE)
    plans = plan_harness(cfg)
    frames = {c: cfg.bench.matrix() @ f.matrix() for c, f in cfg.clips.items()}
    for c, d in (offsets or {}).items():
        frames[c][:3, 3] += d
    world = HarnessWorld(cfg, plans, frames, period=0.01, unseated_clips=unseated)
    ctx = world.CreateDefaultContext()
    sim = Simulator(world, ctx)
    world.GetInputPort("auxiliary.tcp").FixValue(ctx, np.zeros(3))
    world.GetInputPort("auxiliary.tool_z").FixValue(ctx, np.array([0.0, 0.0, -1.0]))
    for k, p in enumerate(tcp_path):
        world.GetInputPort("manipulation.tcp").FixValue(ctx, p)
        world.GetInputPort("active").FixValue(ctx, active(k))
        sim.AdvanceTo(0.01 * (k + 1))
    return world, ctx.get_discrete_state(0).get_value().copy(), frames


def test_world_misses_a_clip_beside_the_route_and_a_push_seats_a_caught_wire() -> None:
    """B6's route (op 1) through C1: on the clip's axis it seats; 15 mm beside it (outside the
    20 mm V-entry less the bundle) it misses; caught on the tab, the push of op 2 seats it."""
    cfg = load_harness_config(EXAMPLE)
    X = cfg.bench.matrix() @ cfg.clips["C1"].matrix()
    along = np.linspace(-0.03, 0.03, 61)

    def through(y: float, z: float = 0.0) -> np.ndarray:
        return (np.column_stack([along, np.full_like(along, y), np.full_like(along, z)])
                @ X[:3, :3].T + X[:3, 3])

    route = lambda k: np.array([1.0, -1.0, 0.0])  # noqa: E731
    for y, expected in ((0.0, 1.0), (0.015, 3.0), (0.005, 2.0)):  # seated / missed / on tab
        world, x, _ = _world_run(through(y), route)
        L = world.layout
        j = next(i for i, ps in enumerate(L.passes) if ps.clip == "C1")
        assert L.pass_(x, j)[1] == expected, (y, L.pass_(x, j))
        assert abs(L.pass_(x, j)[2] - y) < 1e-3
    # caught (fault injection), then pushed 5.3 mm below the tab at the clip's side
    down = np.linspace(0.02, -0.0053, 40)
    push = X[:3, 3] + np.outer(down, X[:3, 2]) + 0.012 * X[:3, 1]
    path = np.vstack([through(0.0), push])
    world, x, _ = _world_run(
        path, lambda k: np.array([1.0, -1.0, 0.0]) if k < 61 else np.array([2.0, -1.0, 0.0]),
        unseated=("C1",))
    L = world.layout
    j = next(i for i, ps in enumerate(L.passes) if ps.clip == "C1")
    assert L.pass_(x, j)[1] == 1.0  # seated by the push
    assert L.clip(x, L.clips.index("C1"))[1] == 1.0


def test_world_pull_without_a_stop_locks_then_slips() -> None:
    """A pull that ignores the indicator (op 0, the 6-pin holder): the fins peak at ~16 N, the
    connector locks, then the end stop drives the force past 30 N and the grasp slips."""
    cfg = load_harness_config(EXAMPLE)
    plan = plan_harness(cfg)[0]
    info = plan.info
    start = plan.trajectory.evaluate(np.array([info["pull_start_s"]])).p[0]
    d = np.asarray(info["pull_direction"])
    s = np.linspace(0.0, TRACK_LENGTH + 0.004, 200)
    taus = np.linspace(info["pull_start_s"], info["pull_end_s"], 200)

    def active(k: int) -> np.ndarray:
        return np.array([0.0, -1.0, taus[k]])

    world, x, _ = _world_run(start + np.outer(s, d), active)
    depth, _, peak, locked, slipped = world.layout.insert(x, 0)
    assert locked == 1.0 and slipped == 1.0
    assert SLIP_FORCE - 2.0 < peak <= SLIP_FORCE  # the last force before the slip
    assert TRACK_LENGTH < depth < TRACK_LENGTH + (SLIP_FORCE - F_GUIDE) / 20e3 + 1e-4
    assert info["fin_force_N"] == pytest.approx(15.0, abs=1e-12)  # the 6-pin holder's FEA


def test_clip_mounted_4_mm_low_is_detected_and_its_re_push_falls_short() -> None:
    """A realistic perturbation of the WORLD (the plan keeps the configured frame, what the
    robot believes): C2 sits 4 mm lower than configured. The route passes 4 mm above its tab
    -> the wires rest on it; the first inspection (crop registered on the clip's walls) fails
    C2; the corrective push goes to the configured depth, 4 mm short of the actual tab -> the
    final inspection still fails C2: a named outcome, the run not completed."""
    m, _, _ = _run(max_operations=2, max_corrections=1,
                   world_clip_offsets={"C2": [0.0, 0.0, -0.004]})
    route = m["operations"][1]
    assert route["clips"]["C2"]["status"] == "on_tab"
    assert route["clips"]["C2"]["z_mm"] == pytest.approx(4.0, abs=1.0)  # TCP over the tab
    assert route["clips"]["C1"]["status"] == "seated" == route["clips"]["C3"]["status"]
    insp = m["inspection"]
    assert insp["C2"]["first"] < 0.5 and insp["C1"]["first"] > 0.9 and insp["C3"]["first"] > 0.9
    assert m["corrective_pushes"] == ["C2"]
    push = m["corrective_push_results"]["C2"]
    # the configured 5.3 mm below the tab is 1.3 mm below the actual one: not past it
    assert push["outcome"].startswith("failed: the push did not pass the tab"), push
    assert push["lowest_z_mm"] == pytest.approx(-1.3, abs=0.5)
    assert insp["C2"]["final"] < 0.5 and m["clips_failed_final"] == ["C2"]
    assert not m["completed"]


def test_push_onto_a_clip_displaced_sideways_stops_on_its_wall() -> None:
    """C1 sits 4 mm to the finger's side of its configured frame (WORLD only): the push at the
    configured side (12 mm) comes down at 8 mm, on the clip's side wall (6-9 mm), and cannot
    seat the wires caught on the tab; at the configured place the same push seats them."""
    cfg = load_harness_config(EXAMPLE)
    X = cfg.bench.matrix() @ cfg.clips["C1"].matrix()
    plans = plan_harness(cfg)
    push = plans[2]  # push C1, side left (+y of the clip)
    assert push.op.clip == "C1" and push.op.side == "left"
    route = plans[1]
    t_r = np.arange(route.t0, route.tf, 0.01)
    t_p = np.arange(push.t0, push.tf, 0.01)
    path = np.vstack([route.trajectory.evaluate(t_r).p, push.trajectory.evaluate(t_p).p])

    def active(k: int) -> np.ndarray:
        return np.array([1.0, -1.0, t_r[k]]) if k < len(t_r) else np.array(
            [2.0, -1.0, t_p[k - len(t_r)]])

    for dy, seated in ((0.0, True), (0.004, False)):
        world, x, _ = _world_run(path, active, unseated=("C1",), offsets={"C1": X[:3, 1] * dy})
        L = world.layout
        j = next(i for i, ps in enumerate(L.passes) if ps.clip == "C1")
        z, _, y = L.clip(x, L.clips.index("C1"))
        assert (L.pass_(x, j)[1] == 1.0) == seated, (dy, L.pass_(x, j))
        assert y == pytest.approx(0.012 - dy, abs=2e-4)  # the side the finger came down at
        if not seated:
            assert z == pytest.approx(0.0, abs=1e-12)  # stopped on the wall's top


def test_tape_checks_the_guns_orientation_not_only_its_place() -> None:
    """The auxiliary TCP on the planned taping path (op 3, tape C2, x_rot 30 deg): with the
    planned tool axis the gun is within 2 mm and 3 deg of Sigma_t x GUN_MOUNT; the same path
    with the mount's RotX(pi) missing (tool z up) or x_rot applied the wrong way round (tilted
    -30 deg) reaches the place but is 180 / 60 deg off: the report names it."""
    from ura.diagrams.cells.harness_report import TAPE_ANGLE_TOL, TAPE_TOL
    from ura.systems.cells.harness_plan import GUN_MOUNT, taping_frame
    from ura.systems.cells.harness_world import HarnessWorld

    cfg = load_harness_config(EXAMPLE)
    plans = plan_harness(cfg)
    plan = plans[3]
    assert plan.op.op == "tape" and plan.op.x_rot_deg == pytest.approx(30.0, abs=1e-12)
    T = taping_frame(cfg, plan.op)
    C = cfg.bench.matrix() @ cfg.clips[plan.op.clip].matrix()
    a = np.radians(30.0)
    z_plan = T[:3, :3] @ GUN_MOUNT[:, 2]
    variants = {"planned": z_plan, "mount RotX(pi) missing": -z_plan,
                "x_rot the wrong way": -(np.cos(a) * C[:3, 2] + np.sin(a) * C[:3, 1])}
    expected_deg = {"planned": 0.0, "mount RotX(pi) missing": 180.0, "x_rot the wrong way": 60.0}
    frames = {c: cfg.bench.matrix() @ f.matrix() for c, f in cfg.clips.items()}
    t = np.arange(plan.t0, plan.tf, 0.01)
    path = plan.trajectory.evaluate(t).p
    for name, z in variants.items():
        world = HarnessWorld(cfg, plans, frames, period=0.01)
        ctx = world.CreateDefaultContext()
        sim = Simulator(world, ctx)
        world.GetInputPort("manipulation.tcp").FixValue(ctx, np.zeros(3))
        world.GetInputPort("auxiliary.tool_z").FixValue(ctx, z)
        for k, p in enumerate(path):
            world.GetInputPort("auxiliary.tcp").FixValue(ctx, p)
            world.GetInputPort("active").FixValue(ctx, np.array([3.0, -1.0, t[k]]))
            sim.AdvanceTo(0.01 * (k + 1))
        d, ang = world.layout.tape(ctx.get_discrete_state(0).get_value(), 0)
        assert d <= TAPE_TOL, name  # at the place in every variant
        assert np.degrees(ang) == pytest.approx(expected_deg[name], abs=1e-6), name
        assert (ang <= TAPE_ANGLE_TOL) == (name == "planned")
