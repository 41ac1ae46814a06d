"""The Fig. 1.16 workflow (WorkflowSupervisor): the whole sequence, and every failure path
ends in its named outcome and the SAFE state (out of the blocks, home), never a hang.

Go/No-Go branch failures run through the hose_qc_cell application (``inject``). The
cut-and-inspect branch is driven at the workflow's device ports: the cutter's and the
microscope's status inputs read constant device states (a cutter reporting FAULT, one that
stays BUSY, a microscope whose focus loop reports FAILED), the inputs the device systems of
``ura.systems.hose`` will drive once wired."""

from __future__ import annotations

import dataclasses as dc

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, VectorLogSink

from ura.diagrams.hose.common import add_hose_cell, wire_controller
from ura.diagrams.run import run_scenario
from ura.diagrams.scenario import ScenarioError, load_scenario
from ura.systems.hose.cell import LOC_NAMES, CellLayout, GraspSpec
from ura.systems.hose.fit import HoseSpec
from ura.systems.hose.workflow import (
    CUTTER_BUSY,
    CUTTER_DONE,
    CUTTER_FAULT,
    INSPECT_DEFECT,
    INSPECT_FOCUS_FAILED,
    INSPECT_OK,
    PH,
    PHASES,
    WorkflowParams,
    WorkflowSupervisor,
    outcome_name,
)


def _qc(**app):
    sc = load_scenario("hose_qc_cell")
    return run_scenario(dc.replace(sc, app=dc.replace(sc.app, **app)), progress=False)["metrics"]


def test_whole_workflow_accepts_nominal_rejects_out_of_tolerance():
    m = _qc()
    assert m["hung"] == 0
    per = {p["class"]: p for p in m["per_hose"]}
    assert per["nominal"]["outcome"] == "accepted"
    assert per["nominal"]["hose_location"] == "accept_bin"
    assert per["undersize"]["outcome"] == "rejected" and per["undersize"]["go_test"] == "no_go"
    assert per["oversize"]["outcome"] == "rejected" and per["oversize"]["nogo_test"] == "go"
    for p in m["per_hose"]:
        assert p["phase"] == "done" and p["tcp_at_home"]
        assert p["spiral_attempts"] >= 2  # one search per unit at least


@pytest.mark.parametrize("inject", ["spiral_exhausted", "gonogo_ambiguous", "pick_failed"])
def test_gonogo_branch_failures_end_named_and_safe(inject):
    m = _qc(inject=inject, hoses=1)
    assert m["hung"] == 0
    assert m["outcomes"] == {inject: 1}
    assert m["safe"]
    p = m["per_hose"][0]
    assert p["phase"] == "safe" and p["tcp_at_home"]
    if inject == "spiral_exhausted":
        assert p["hose_location"] == "held"  # kept in the gripper for the operator


def test_device_failures_need_the_cut_branch():
    with pytest.raises(ScenarioError, match="cut_and_inspect"):
        _qc(inject="cutter_fault")


@pytest.mark.slow
@pytest.mark.parametrize("inject", ["cutter_fault", "focus_not_reached"])
def test_device_failures_with_the_real_device_systems(inject):
    """The cutter (CutterSystem, simulated board stalling mid-stroke) and the microscope
    (Algorithms 1-2 on the simulated camera, an unreachable T_f) at the workflow's ports."""
    sc = load_scenario("hose_qc_cell")
    sc = dc.replace(sc, duration=45.0, app=dc.replace(
        sc.app, hoses=1, gonogo=False, cut_and_inspect=True, inject=inject))
    m = run_scenario(sc, progress=False)["metrics"]
    assert m["hung"] == 0 and m["outcomes"] == {inject: 1} and m["safe"]


@pytest.mark.slow
def test_hose_cut_and_inspect_app():
    m = run_scenario(load_scenario("hose_cut_and_inspect"), progress=False)["metrics"]
    for key in ("centring_iterations", "focus_iterations", "final_focus_metric",
                "burr_case_detected"):
        assert key in m
    assert m["burr_case_detected"] is True
    for kind in ("double", "single"):
        p = m["per_kind"][kind]
        assert p["outcome"] == "accepted"
        assert p["final_focus_metric"] >= 400.0  # T_f reached (Algorithm 2's stop)
        assert p["centring_iterations"] >= 1 and p["focus_iterations"] >= 1


def _cut_run(cutter_state, inspect_state, t=16.0):
    lay, g = CellLayout(), GraspSpec()
    b = DiagramBuilder()
    cell = add_hose_cell(b, "c", lay, HoseSpec(), g, seed=1, noise_std=0.003)
    wf = b.AddSystem(WorkflowSupervisor(lay, WorkflowParams(
        gonogo=False, cut_and_inspect=True, device_timeout=3.0)))
    wire_controller(b, cell, wf)
    for port, value in (("cutter_status", [cutter_state, 0.0]),
                        ("inspect_status", [inspect_state, 4.0, 6.0, 406.0]),
                        ("inspect_tcp", lay.microscope)):
        src = b.AddSystem(ConstantVectorSource(np.asarray(value, float)))
        b.Connect(src.get_output_port(), wf.GetInputPort(port))
    log = b.AddSystem(VectorLogSink(8, 0.02))
    b.Connect(wf.GetOutputPort("status"), log.get_input_port())
    hlog = b.AddSystem(VectorLogSink(6, 0.02))
    b.Connect(cell.model.GetOutputPort("hose_state"), hlog.get_input_port())
    tlog = b.AddSystem(VectorLogSink(3, 0.02))
    b.Connect(cell.model.GetOutputPort("tcp_state"), tlog.get_input_port())
    sim = Simulator(b.Build())
    sim.AdvanceTo(t)
    ctx = sim.get_context()
    st = log.FindLog(ctx).data()
    return st, hlog.FindLog(ctx).data()[:, -1], tlog.FindLog(ctx).data()[:, -1], lay


@pytest.mark.parametrize("cutter, inspect, outcome", [
    (CUTTER_FAULT, INSPECT_OK, "cutter_fault"),
    (CUTTER_BUSY, INSPECT_OK, "cutter_fault"),  # never done: the device timeout, not a hang
    (CUTTER_DONE, INSPECT_FOCUS_FAILED, "focus_not_reached"),
    (CUTTER_DONE, INSPECT_OK, "accepted"),
    (CUTTER_DONE, INSPECT_DEFECT, "rejected"),  # e.g. the burr case
])
def test_cut_and_inspect_paths(cutter, inspect, outcome):
    st, hose, tcp, lay = _cut_run(cutter, inspect)
    final = st[:, -1]
    assert outcome_name(final[1]) == outcome
    phases = {PHASES[int(p)] for p in st[0]}
    assert {"cut_search", "cut"} <= phases  # the hose went into the cutter's block
    assert np.linalg.norm(tcp - np.asarray(lay.home)) < 1e-3
    if outcome in ("accepted", "rejected"):
        assert int(final[0]) == PH["done"]
        assert final[7] == pytest.approx(406.0, abs=1e-9)  # the microscope's F_c reported
        assert LOC_NAMES[int(hose[0])] == ("accept_bin" if outcome == "accepted"
                                           else "reject_bin")
    else:
        assert int(final[0]) == PH["safe"]
        assert int(hose[1]) < 0  # out of every block


def test_workflow_needs_a_branch():
    with pytest.raises(ValueError, match="enable"):
        WorkflowSupervisor(CellLayout(), WorkflowParams(gonogo=False, cut_and_inspect=False))
