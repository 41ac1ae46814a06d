"""Short runs of the four tactile application diagrams, asserting physical outcomes."""

from __future__ import annotations

import dataclasses

import pytest
from pydrake.systems.analysis import Simulator

from ura.diagrams.app import collect_logs
from ura.diagrams.scenario import load_scenario


def _run(builder, name: str, duration: float | None = None, **spec_overrides):
    sc = load_scenario(name)
    if spec_overrides:
        sc.tactile[0] = dataclasses.replace(sc.tactile[0], **spec_overrides)
    app = builder(sc)
    sim = Simulator(app.diagram)
    sim.Initialize()
    sim.AdvanceTo(duration if duration is not None else sc.duration)
    return app.metrics(collect_logs(app, sim.get_context()))


def test_cable_alignment_symmetric_within_five_steps() -> None:
    from ura.diagrams.tactile_alignment import build_cable_alignment_diagram

    m = _run(build_cable_alignment_diagram, "cable_alignment", 2.4, alignment_trials=1)
    assert len(m["trials"]) == 2  # R = 2 mm and 3 mm (thesis)
    for t in m["trials"]:
        assert abs(t["initial_angle_deg"]) > 5 or abs(t["initial_offset_mm"]) > 0.5
        assert t["aligned"] and t["corrective_steps"] <= 5
        assert abs(t["final_angle_deg"]) <= 2.0 and abs(t["final_offset_mm"]) <= 0.5
        assert t["pressure_error_rel"] < 0.05  # measured pressure reaches the target


def test_grasp_and_lift_cables_hold_at_p_mean_plus_10() -> None:
    from ura.diagrams.tactile_grasp import build_grasp_and_lift_diagram

    m = _run(build_grasp_and_lift_diagram, "grasp_and_lift",
             objects=["cable_r1", "cable_r2", "cable_r3"], force_margins=[0.1])
    assert [r["P_mean+10%"] for r in m["table_1_3"]] == [100.0] * 3
    for t in m["trials"]:
        assert t["finished"] and t["max_slip_mm"] < 1.0
        # Eq. 1.21 with the true (seeded) mass and mu holds for every held object
        assert t["F_achieved_N"] >= t["F_min_eq121_true_N"]


@pytest.mark.slow
def test_tactile_calibration_is_physical_and_closed_form_not_worse() -> None:
    from ura.diagrams.tactile import build_tactile_calibration_diagram

    m = _run(build_tactile_calibration_diagram, "tactile_calibration", bo_calls=15)
    for r in m["radii"].values():
        assert r["E_cable"] > r["E_sili"]
        assert r["identified_residual"] <= r["bo_residual"] * 1.05


@pytest.mark.slow
def test_connector_pull_stops_in_thesis_band() -> None:
    from ura.diagrams.tactile import build_connector_pull_diagram

    m = _run(build_connector_pull_diagram, "connector_pull")
    assert m["stopped_by_indicator"]
    assert 15.0 <= m["pull_force_at_stop_N"] <= 20.0 and m["pull_force_at_stop_N"] < 30.0
