"""The microscope at the hose workflow's ports: the camera fed by the hose tip in the cell frame,
the inspection loop driving an arm target (inspect_tcp) until inspect_status says ok / defect."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import PassThrough

from ura.systems.hose import workflow
from ura.systems.hose.microscope_cell import (
    INSPECT_DEFECT,
    INSPECT_IDLE,
    INSPECT_OK,
    INSPECT_RUNNING,
    add_inspection_loop,
    add_microscope_station,
    microscope_frame,
)

P_FOCUS = np.array([0.0, 0.35, 0.12])  # [m] the cell layout's microscope point
COLUMN = 0.045  # [m] grip -> tip along the insertion axis (+x)


class StepArm(LeafSystem):
    """A toy arm: the TCP jumps to the target every 0.1 s; tip = TCP + column + grasp error."""

    def __init__(self, tcp0, tip_offset):
        super().__init__()
        self._off = np.asarray(tip_offset, float)
        self._u = self.DeclareVectorInputPort("tcp_desired", 3)
        self._x = self.DeclareDiscreteState(BasicVector(np.asarray(tcp0, float)))
        self.DeclarePeriodicDiscreteUpdateEvent(0.1, 0.05, self._step)
        self.DeclareStateOutputPort("tcp_state", self._x)
        self.DeclareVectorOutputPort("tip", 3, lambda c, o: o.SetFromVector(
            c.get_discrete_state(self._x).value() + self._off), prerequisites_of_calc={
                self.xd_ticket()})

    def _step(self, context, xd):
        xd.get_mutable_vector(self._x).SetFromVector(self._u.Eval(context))


def _rig(kind):
    X = microscope_frame(P_FOCUS)
    off = np.array([COLUMN, 4e-4, -5e-4])  # tip 0.4 / -0.5 mm off in the grasp
    tcp0 = P_FOCUS - off - np.array([0.027, 0.0, 0.0])  # 27 mm short of (beyond) the focus
    b = DiagramBuilder()
    arm = b.AddSystem(StepArm(tcp0, off))
    cam = add_microscope_station(b, arm.GetOutputPort("tip"), kind, X)
    req = b.AddSystem(PassThrough(1))
    loop = add_inspection_loop(b, cam.color_image_output_port(), arm.GetOutputPort("tcp_state"),
                               req.get_output_port(), X.rotation())
    b.ExportInput(req.get_input_port(), "inspect_request")
    b.Connect(loop.inspect_tcp_output_port(), arm.GetInputPort("tcp_desired"))
    b.ExportOutput(loop.inspect_status_output_port(), "inspect_status")
    b.ExportOutput(arm.GetOutputPort("tip"), "tip")
    d = b.Build()
    sim = Simulator(d)
    d.GetInputPort("inspect_request").FixValue(sim.get_mutable_context(), [1.0])
    return d, sim


def _until_done(d, sim, t_end):
    seen = []
    t = sim.get_context().get_time()
    while t < t_end:
        t += 0.5
        sim.AdvanceTo(t)
        st = d.GetOutputPort("inspect_status").Eval(sim.get_context())
        seen.append(int(st[0]))
        if st[0] >= INSPECT_OK:
            break
    tip = d.GetOutputPort("tip").Eval(sim.get_context())
    return np.asarray(st), seen, tip


def _run(kind, t_end=12.0):
    d, sim = _rig(kind)
    return _until_done(d, sim, t_end)


def test_codes_are_the_workflows():
    assert (INSPECT_IDLE, INSPECT_RUNNING, INSPECT_OK, INSPECT_DEFECT) == (
        workflow.INSPECT_IDLE, workflow.INSPECT_RUNNING, workflow.INSPECT_OK,
        workflow.INSPECT_DEFECT)


def test_frame_looks_back_along_the_insertion_axis():
    X = microscope_frame(P_FOCUS)
    np.testing.assert_allclose(X.rotation().matrix()[:, 2], [-1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(X.inverse() @ P_FOCUS, [0.0, 0.0, 0.100], atol=1e-12)


def test_inspection_drives_the_arm_to_focus_and_centre():
    st, seen, tip = _run("double")
    assert st[0] == INSPECT_OK and INSPECT_RUNNING in seen
    assert st[1] >= 1 and st[2] >= 1 and st[3] >= 400.0  # iterations, F_c >= T_f
    # the tip ends on the optical axis (within the 10 px ~ 78 um tolerance plus the double
    # lumen's centroid offset from the outer centre) and within the depth of field
    assert np.hypot(tip[1] - P_FOCUS[1], tip[2] - P_FOCUS[2]) < 0.4e-3
    assert abs(tip[0] - P_FOCUS[0]) < 4e-3  # 27 - 3 x 10 mm: 3 mm, where F_c > T_f already


def test_burred_section_is_a_defect():
    st, _, _ = _run("single_burr")
    assert st[0] == INSPECT_DEFECT
    assert st[3] >= 400.0


@pytest.mark.parametrize("kind", ["single"])
def test_single_lumen_ok(kind):
    st, _, tip = _run(kind)
    assert st[0] == INSPECT_OK and st[3] >= 400.0
    # the single lumen is concentric: its centroid is the centre, so tighter than the double
    assert np.hypot(tip[1] - P_FOCUS[1], tip[2] - P_FOCUS[2]) < 0.15e-3


def test_request_drop_resets_for_the_next_inspection():
    d, sim = _rig("single")
    st, _, tip1 = _until_done(d, sim, 12.0)
    assert st[0] == INSPECT_OK
    d.GetInputPort("inspect_request").FixValue(sim.get_mutable_context(), [0.0])
    sim.AdvanceTo(sim.get_context().get_time() + 1.0)
    st = d.GetOutputPort("inspect_status").Eval(sim.get_context())
    assert st[0] == INSPECT_IDLE
    # the arm holds where it was (inspect_tcp follows the TCP while idle)
    np.testing.assert_allclose(d.GetOutputPort("tip").Eval(sim.get_context()), tip1, atol=1e-9)
    d.GetInputPort("inspect_request").FixValue(sim.get_mutable_context(), [1.0])
    st, seen, tip2 = _until_done(d, sim, sim.get_context().get_time() + 12.0)
    assert st[0] == INSPECT_OK and INSPECT_RUNNING in seen
    # in focus already, but the single lumen's F (~405-420 in focus, read noise from frame to
    # frame) may dip below T_f once: then a 10 mm probe and back, reversed and halved
    assert st[2] <= 3
    assert np.hypot(*(tip2 - tip1)[1:]) < 0.2e-3 and abs(tip2[0] - P_FOCUS[0]) < 6e-3
