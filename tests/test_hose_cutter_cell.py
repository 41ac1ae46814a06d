"""The cutter at the hose workflow's ports: a cut request level in, [state, code] out."""

from __future__ import annotations

from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from ura.systems.hose import workflow
from ura.systems.hose.cutter import CUTTER_STALL, SimCutterBackend
from ura.systems.hose.cutter_cell import (
    CUTTER_BUSY,
    CUTTER_DONE,
    CUTTER_FAULT,
    CUTTER_IDLE,
    add_cutter,
)
from ura.systems.hose.cutter_protocol import CutterParams

FASTP = CutterParams(feed=0.05, homing_feed=0.05)  # [m/s] 20x the board, to keep tests short


def _rig(backend):
    b = DiagramBuilder()
    cut, ad = add_cutter(b, backend)
    b.ExportInput(ad.GetInputPort("cutter_command"), "cutter_command")
    b.ExportOutput(ad.GetOutputPort("cutter_status"), "cutter_status")
    d = b.Build()
    sim = Simulator(d)
    ctx = sim.get_mutable_context()
    d.get_input_port(0).FixValue(ctx, [0.0])
    sim.Initialize()

    def status():
        return d.get_output_port(0).Eval(sim.get_context())

    return sim, d, ctx, cut, status


def test_state_codes_are_the_workflows():
    assert (CUTTER_IDLE, CUTTER_BUSY, CUTTER_DONE, CUTTER_FAULT) == (
        workflow.CUTTER_IDLE, workflow.CUTTER_BUSY, workflow.CUTTER_DONE, workflow.CUTTER_FAULT)


def test_request_level_makes_one_cut_per_rising_edge():
    sim, d, ctx, cut, status = _rig(SimCutterBackend(FASTP, start=0.010))
    sim.AdvanceTo(0.5)  # homing (0.2 s) and the move to the 2 mm park position
    assert status()[0] == CUTTER_IDLE
    d.get_input_port(0).FixValue(ctx, [1.0])
    sim.AdvanceTo(0.6)
    assert status()[0] == CUTTER_BUSY
    sim.AdvanceTo(2.0)  # 2 x 26 mm at 50 mm/s: 1.04 s
    assert status()[0] == CUTTER_DONE
    st = cut.get_output_port(0).Eval(cut.GetMyContextFromRoot(sim.get_context()))
    assert st[4] == 1.0 and abs(st[0] - 0.002) < 1e-6  # one cut, back at the park position
    sim.AdvanceTo(3.0)  # the level held high: no second cut
    assert cut.get_output_port(0).Eval(cut.GetMyContextFromRoot(sim.get_context()))[4] == 1.0
    d.get_input_port(0).FixValue(ctx, [0.0])
    sim.AdvanceTo(3.2)
    assert status()[0] == CUTTER_IDLE
    d.get_input_port(0).FixValue(ctx, [1.0])
    sim.AdvanceTo(5.0)
    assert status()[0] == CUTTER_DONE
    assert cut.get_output_port(0).Eval(cut.GetMyContextFromRoot(sim.get_context()))[4] == 2.0


def test_cutter_fault_reaches_the_workflow_with_its_code():
    sim, d, ctx, cut, status = _rig(SimCutterBackend(FASTP, start=0.010, stall_at=0.020))
    sim.AdvanceTo(0.5)
    d.get_input_port(0).FixValue(ctx, [1.0])  # the cut stroke jams at 20 mm
    sim.AdvanceTo(1.5)
    st = status()
    assert st[0] == CUTTER_FAULT and st[1] == CUTTER_STALL
    code, why = cut.fault(cut.GetMyContextFromRoot(sim.get_context()))
    assert code == CUTTER_STALL and "20.000 mm" in why
