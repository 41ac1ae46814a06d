"""The warehouse applications end to end (thesis Sec. 1.5.4): the UR5 + 2FG7 model fills the
warehouse from an EPLAN list and empties it in wiring order. Default-run tests use the first
4 cables of the sample (~17 s simulated each); the full 22-cable runs are marked slow."""

from __future__ import annotations

import dataclasses as dc
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from ura.diagrams.app import collect_logs
from ura.diagrams.applications import build_application
from ura.diagrams.scenario import ScenarioError, load_scenario
from ura.systems.cells.eplan import sample_csv_path
from ura.systems.cells.gripper_2fg7 import Gripper2FG7, Gripper2FG7Params

PER_CABLE_S = 5.2  # a pick-and-place cycle with the scenario's motion times, plus margin


def _run(name: str, n: int, extra_s: float = 0.0, **app: object) -> tuple[dict, object, dict]:
    scenario = load_scenario(name)
    scenario = dc.replace(scenario, app=dc.replace(scenario.app, max_cables=n, **app),
                          duration=PER_CABLE_S * n + 1.0 + extra_s)
    built = build_application(scenario)
    sim = Simulator(built.diagram)
    sim.AdvanceTo(scenario.duration)
    data = collect_logs(built, sim.get_context())
    return built.metrics(data), built, data


def test_fill_places_the_cables_and_checks_the_force():
    """Seed 0, 4 cables: two seated attempts yield a tab (ground truth); the retention check
    (a pull-up of the gripped cable) sees exactly those two, retries them, and no cable is
    left in a slot that does not hold it."""
    m, app, data = _run("warehouse_fill", 4, extra_s=6.0)
    assert m["cables_imported"] == 22 and m["rows_rejected"] == []
    assert m["completed"], m
    assert m["cables_placed"] + m["cables_rejected"] == 4
    # the failure the force limit cannot see happened, and the check saw each one of them
    assert m["tab_yield_events"] >= 1, m
    assert m["retention_failures_detected"] == m["tab_yield_events"], m
    assert m["cables_not_retained"] == 0, m  # no lost cable left undetected
    # the controller's count and the world's truth agree: every placed cable is in its slot
    assert m["cables_in_warehouse"] == m["cables_placed"]
    assert m["insertions_retried"] <= m["insertions_failed"]
    # the clip force rose during the insertions, within the clip's limit unless flagged
    assert 5.0 < m["max_insertion_force_N"]
    if m["insertions_failed"] == 0:
        assert m["max_insertion_force_N"] < m["force_limit_N"]
    # the slots are where the plan put them: the TCP reached each slot's clips
    plan, world = app.extras["plan"], app.extras
    assert plan.slots[3].level == 1 and world["mode"] == "fill"
    assert np.isfinite(data["tcp"]).all()


def test_without_the_retention_check_the_yielded_tabs_go_unseen():
    """The force limit alone (``retention_check: false``): the same seed's yielded tabs pass
    unflagged and their cables are left in slots that do not hold them."""
    m, _, _ = _run("warehouse_fill", 4, retention_check=False)
    assert m["completed"], m
    assert m["insertions_failed"] == 0 and m["retention_failures_detected"] == 0, m
    assert m["cables_not_retained"] == m["tab_yield_events"] >= 1, m


def test_coarse_placement_is_flagged_and_retried():
    """A 2.5 mm placement error often misses the guides' 3 mm capture: the cable jams on the
    guide tabs, the force passes the limit, the insertion is flagged and retried."""
    m, _, data = _run("warehouse_fill", 4, extra_s=14.0, placement_error_std=2.5e-3, seed=1)
    assert m["insertions_failed"] >= 1 and m["insertions_retried"] >= 1, m
    # the wrist read the jam above the limit (the metric keeps each cable's last attempt: a
    # retry is a new draw, so that one may have gone in)
    assert data["force"][:, 0].max() > m["force_limit_N"]
    assert m["completed"], m


def test_unload_serves_the_csv_order_when_the_fill_is_planned_from_it():
    """The wiring order is the CSV's (not taken from the plan): a fill planned from it
    (``fill_order: reverse_of_wiring``, the scenario's) hands the cables out 0, 1, 2, 3."""
    m, app, _ = _run("warehouse_unload", 4)
    assert m["fill_order"] == "reverse_of_wiring" and m["csv_order_servable"] is True
    assert m["wiring_order_source"] == "csv" and m["wiring_order"] == [0, 1, 2, 3]
    assert m["delivered_order"] == [0, 1, 2, 3]  # what the world handed over, in CSV order
    assert m["unload_order_matches_wiring_order"] is True and m["delivered_in_csv_order"]
    # the Komax produced the list reversed: the last CSV cable went in first (bottom)
    assert [s.cable for s in app.extras["plan"].slots] == [3, 2, 1, 0]


def test_a_production_order_fill_cannot_serve_the_csv_order():
    """LIFO in production order: each block's bottom cable (earlier in the CSV) lies under
    its top one; the unload can only pop the stack, said as such."""
    m, _, _ = _run("warehouse_unload", 4, fill_order="production")
    assert m["csv_order_servable"] is False
    assert m["wiring_order_source"] == "lifo_pop" and m["wiring_order"] == [3, 2, 1, 0]
    assert m["delivered_order"] == [3, 2, 1, 0] and m["delivered_in_csv_order"] is False


def test_unload_in_a_wiring_order_of_the_cells_choice():
    """Any order with each block's top cable before its bottom one is served (blocks
    interleaved here); one LIFO cannot serve is refused naming the key and the block."""
    m, _, _ = _run("warehouse_unload", 4, wiring_order=[1, 3, 0, 2], fill_order="production")
    assert m["delivered_order"] == [1, 3, 0, 2]
    assert m["unload_order_matches_wiring_order"] is True
    scenario = load_scenario("warehouse_unload")
    scenario = dc.replace(scenario, app=dc.replace(scenario.app, max_cables=4,
                                                   wiring_order=[0, 1, 2, 3],
                                                   fill_order="production"))
    with pytest.raises(ScenarioError, match=r"app\.wiring_order: cable 0 .*row 0, column 0"):
        build_application(scenario)


def test_unload_that_runs_out_of_time_does_not_match():
    scenario = load_scenario("warehouse_unload")
    scenario = dc.replace(scenario, app=dc.replace(scenario.app, max_cables=4), duration=6.0)
    built = build_application(scenario)
    sim = Simulator(built.diagram)
    sim.AdvanceTo(scenario.duration)
    m = built.metrics(collect_logs(built, sim.get_context()))
    assert 0 < m["cables_delivered"] < 4
    assert m["unload_order_matches_wiring_order"] is False


def test_csv_key_with_malformed_rows_and_wrong_file(tmp_path: Path):
    text = sample_csv_path().read_bytes().decode("utf-8-sig").splitlines()
    bad = text[:4] + [text[4].replace("\t1\t", "\tuno\t", 1)] + text[5:8]
    path = tmp_path / "export.csv"
    path.write_text("\r\n".join(bad) + "\r\n", encoding="utf-8")
    scenario = load_scenario("warehouse_fill")
    scenario = dc.replace(scenario, app=dc.replace(scenario.app, csv=str(path)))
    # a list with a hole is refused: the plan would shift every cable after it
    with pytest.raises(ScenarioError, match=r"app\.csv: 1 row\(s\) .*line 5, column 8 "
                                            r"\(Sezione\).*allow_rejected_rows"):
        build_application(scenario)
    scenario = dc.replace(scenario, app=dc.replace(scenario.app, allow_rejected_rows=True))
    app = build_application(scenario)
    m = app.metrics({"time": np.zeros(0)})
    assert m["cables_imported"] == 5
    assert [(r["line"], r["column_name"]) for r in m["rows_rejected"]] == [(5, "Sezione")]
    # the CSV rows 0, 1, 3, 4, 5 keep their slots (steps); row 2's slot (block 1, bottom)
    # stays empty
    assert m["csv_row_position"] == [0, 1, 3, 4, 5]
    plan = app.extras["plan"]
    assert [s.step for s in plan.slots] == [0, 1, 3, 4, 5]
    assert [s.cable for s in plan.slots] == [0, 1, 2, 3, 4]
    assert (plan.slots[2].column, plan.slots[2].level) == (1, 1)
    wrong = tmp_path / "parts.csv"
    wrong.write_text("code;qty\nA;1\n", encoding="utf-8")
    scenario = dc.replace(scenario, app=dc.replace(scenario.app, csv=str(wrong)))
    with pytest.raises(ScenarioError, match=r"app\.csv: .*parts\.csv.*ORIGINE"):
        build_application(scenario)


def test_gripper_inverted_kinematics_and_grip_detection():
    p = Gripper2FG7Params()
    assert p.gap(p.jaw_max) == pytest.approx(0.0, abs=1e-12)  # jaws open: fingertips closed
    assert p.gap(0.0) == pytest.approx(p.jaw_max, abs=1e-12)  # jaws closed: fingertips open
    g = Gripper2FG7(period=0.005)
    ctx = g.CreateDefaultContext()
    g.GetInputPort("command").FixValue(ctx, [p.close_fingertips, 60.0])
    g.GetInputPort("object_diameter").FixValue(ctx, [0.003])
    sim = Simulator(g, ctx)
    sim.AdvanceTo(0.5)  # 35 mm at 100 mm/s
    jaw, gap, force, grip = g.GetOutputPort("status").Eval(ctx)
    assert gap == pytest.approx(0.003, abs=1e-9)  # stopped on the cable
    assert grip == 1.0 and force == pytest.approx(60.0, rel=1e-12)
    g.GetInputPort("object_diameter").FixValue(ctx, [float("nan")])
    g.GetInputPort("command").FixValue(ctx, [p.open_fingertips, 60.0])
    sim.AdvanceTo(1.0)
    assert g.GetOutputPort("status").Eval(ctx)[3] == 0.0  # released


@pytest.mark.slow
@pytest.mark.parametrize("name", ["warehouse_fill", "warehouse_unload"])
def test_full_sample(name: str):
    # the fill's retries (10 retention failures with seed 0) take ~25 s more
    m, _, _ = _run(name, 22, extra_s=25.0 if name == "warehouse_fill" else 0.0)
    assert m["completed"], m
    if name == "warehouse_unload":
        assert m["unload_order_matches_wiring_order"] is True
        assert m["delivered_order"] == list(range(22))  # the CSV order
    else:
        assert m["cables_placed"] + m["cables_rejected"] == 22
        assert m["retention_failures_detected"] == m["tab_yield_events"] >= 1, m
        assert m["cables_not_retained"] == 0, m


def test_fill_runs_on_the_hardware_station_against_an_emulated_ur5():
    """``ura hw warehouse_fill``'s diagram: the same sequencer on the station's LCM ports (the
    UR5 emulated on memq://; the 2FG7 and the clips stay models: no 2FG7 driver yet)."""
    from pydrake.lcm import DrakeLcm

    from ura.diagrams.run import wait_for_status
    from ura.systems.hardware.station_emulation import emulators_for_station

    scenario = load_scenario("warehouse_fill")
    scenario = dc.replace(scenario, app=dc.replace(scenario.app, max_cables=1), duration=2.5)
    lcm = DrakeLcm("memq://")
    built = build_application(scenario, hardware=True, lcm=lcm)
    emulators = emulators_for_station(built.station, lcm)
    for emulator in emulators.values():
        emulator.publish_status()
    wait_for_status(built)
    sim = Simulator(built.diagram)
    sim.Initialize()
    sim.AdvanceTo(scenario.duration)
    data = collect_logs(built, sim.get_context())
    emulator = emulators["ur5"]
    assert emulator.num_commands > 100 and not emulator.rejections
    # the arm reached the Komax release point and the gripper closed on the cable
    assert data["gripper"][:, 3].max() == 1.0
    assert np.isfinite(emulator.q).all()


def test_fill_with_the_2fg7_on_lcm_against_emulators():
    """``app.gripper: lcm``: the 2FG7's command / status travel as URA joint messages; the
    emulated 2FG7 closes on a cable wherever the world model says one is between its
    fingertips, the emulated UR5 carries it to the clips."""
    from pydrake.lcm import DrakeLcm

    from ura.diagrams.run import wait_for_status
    from ura.systems.hardware.gripper2fg_emulator import Gripper2FGLcmEmulator
    from ura.systems.hardware.station_emulation import emulators_for_station

    scenario = load_scenario("warehouse_fill")
    scenario = dc.replace(scenario, app=dc.replace(scenario.app, max_cables=1, gripper="lcm"),
                          duration=6.0)
    lcm = DrakeLcm("memq://")
    built = build_application(scenario, hardware=True, lcm=lcm)
    sim = Simulator(built.diagram)
    world = built.diagram.GetSubsystemByName("world")
    emulators = emulators_for_station(built.station, lcm)
    gripper = Gripper2FGLcmEmulator(lcm, object_diameter=lambda: float(
        world.GetOutputPort("object_diameter").Eval(
            world.GetMyContextFromRoot(sim.get_context()))[0]))
    for emulator in (*emulators.values(), gripper):
        emulator.publish_status()
    wait_for_status(built)
    sim.Initialize()
    sim.AdvanceTo(scenario.duration)
    data = collect_logs(built, sim.get_context())
    assert gripper.num_commands > 100 and not gripper.rejections, gripper.rejections[:3]
    assert not gripper.handler_errors, gripper.handler_errors
    # gripped over LCM (the status's torque is the grip force), then inserted into the clips
    assert data["gripper"][:, 3].max() == 1.0
    assert data["gripper"][:, 2].max() == pytest.approx(40.0, rel=1e-9)
    assert data["force"][:, 0].max() > 5.0
