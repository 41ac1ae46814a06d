"""The microscope in the hose cell: a camera port fed by the hose tip, and the inspection loop
at the workflow's ports (``ura.systems.hose.workflow``: ``inspect_request`` in,
``inspect_status`` (4,) and ``inspect_tcp`` (3,) out).

* :func:`microscope_frame` - X_cell_C of a microscope focused at a point of the cell, looking
  against the hose's insertion axis (the tip faces the lens): Z_C = -axis, X_C = cell y.
* :class:`TipHosePose` + :func:`add_microscope_station` - the simulated microscope in a scene of
  its own (a SceneGraph with the section model and the backlight): the section's cut face is
  placed at the hose tip given in the cell frame (input ``tip`` (3,) [m], e.g. the tip of the
  cell model's ``hose_state``), so any arm model that moves the tip moves the image.
* :func:`add_inspection_loop` - Algorithm 1 and Algorithm 2 and the sequencer
  (``microscope_sim.CutInspectSequencer``) behind the request; :class:`InspectTcp` turns the
  loops' ``p_C`` corrections into the arm target ``inspect_tcp = tcp_0 + R_cell_C p_C`` (tcp_0:
  the TCP when the request rose; the hose is held rigidly, so the TCP moves with the face).
  ``inspect_status`` = [state, centring iterations, focus iterations, last F_c] with the states
  of the workflow: 0 idle, 1 running, 2 ok, 3 focus failed (or centring failed / section not
  in view: the section could not be inspected), 4 defect (burrs).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import FramePoseVector, SceneGraph
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import Context, DiagramBuilder, LeafSystem, OutputPort
from pydrake.systems.primitives import Adder

from .microscope import MicroscopeOptics, SimulatedMicroscope, add_simulated_microscope
from .microscope_control import (
    CentringParams,
    MicroscopeAutofocus,
    MicroscopeCentring,
)
from .microscope_sim import CutInspectSequencer, IdealArmHosePose

INSPECT_IDLE, INSPECT_RUNNING, INSPECT_OK, INSPECT_FOCUS_FAILED, INSPECT_DEFECT = range(5)


def microscope_frame(p_focus: np.ndarray, axis: np.ndarray = (1.0, 0.0, 0.0),
                     s_focus: float = MicroscopeOptics.s_focus) -> RigidTransform:
    """X_cell_C: the camera s_focus [m] ahead of ``p_focus`` along ``axis`` (the hose's
    insertion direction, unit), looking back at it (Z_C = -axis); X_C is the cell's y unless
    the axis is along y (then the cell's x)."""
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    z = -a
    ref = np.array([0.0, 1.0, 0.0]) if abs(a[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = ref - ref.dot(z) * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return RigidTransform(RotationMatrix(np.column_stack([x, y, z])),
                          np.asarray(p_focus, float) + s_focus * a)


class TipHosePose(IdealArmHosePose):
    """The section's cut face at the hose tip, its frame H aligned with C (the face towards
    the lens): X_CH = translation(X_C_cell tip + p_C).

    Inputs ``tip`` (3,) [m] in the cell frame, ``p_C`` (3,) [m] an extra offset (zero in
    :func:`add_microscope_station`); output ``geometry_pose``. The microscope's SceneGraph
    world is the camera frame C (the camera sits at its origin).
    """

    def __init__(self, scene_graph: SceneGraph, kind: str, X_cell_C: RigidTransform) -> None:
        super().__init__(scene_graph, kind, np.zeros(3))
        self._X_C_cell = X_cell_C.inverse()
        self._tip = self.DeclareVectorInputPort("tip", 3)

    def _pose(self, context: Context, out: AbstractValue) -> None:
        p_C = self._X_C_cell @ np.asarray(self._tip.Eval(context), float) + np.asarray(
            self._p.Eval(context), float)
        poses = FramePoseVector()
        poses.set_value(self._frame, RigidTransform(p_C))
        out.set_value(poses)


def add_microscope_station(builder: DiagramBuilder, tip_port: OutputPort, kind: str,
                           X_cell_C: RigidTransform, optics: MicroscopeOptics | None = None,
                           name: str = "microscope") -> SimulatedMicroscope:
    """A SceneGraph of its own with the section (``kind``) at the hose tip, the camera and the
    thin-lens blur; the returned object's ``color_image_output_port()`` is the camera port."""
    sg = builder.AddNamedSystem(f"{name}_scene", SceneGraph())
    pose = builder.AddNamedSystem(f"{name}_hose_pose", TipHosePose(sg, kind, X_cell_C))
    builder.Connect(pose.GetOutputPort("geometry_pose"), sg.get_source_pose_port(pose.source_id))
    builder.Connect(tip_port, pose.GetInputPort("tip"))
    zero = builder.AddNamedSystem(f"{name}_zero", _Zero3())
    builder.Connect(zero.get_output_port(0), pose.GetInputPort("p_C"))
    return add_simulated_microscope(builder, sg, RigidTransform(), optics, name)


class _Zero3(LeafSystem):
    def __init__(self) -> None:
        super().__init__()
        self.DeclareVectorOutputPort("zero", 3, lambda c, o: o.SetFromVector(np.zeros(3)))


class InspectTcp(LeafSystem):
    """inspect_tcp = tcp_0 + R_cell_C p_C (module docstring).

    Inputs: ``tcp_state`` (3,) [m, cell], ``request`` (1,), ``p_C`` (3,) [m]. Output:
    ``inspect_tcp`` (3,) [m]. Discrete state (4,): tcp_0 (3) latched when the request rises,
    the request at the last tick.
    """

    def __init__(self, R_cell_C: RotationMatrix, period: float) -> None:
        super().__init__()
        self._R = R_cell_C.matrix()
        self._tcp = self.DeclareVectorInputPort("tcp_state", 3)
        self._req = self.DeclareVectorInputPort("request", 1)
        self._p = self.DeclareVectorInputPort("p_C", 3)
        self._x = self.DeclareDiscreteState(4)
        self.DeclarePeriodicDiscreteUpdateEvent(float(period), 0.0, self._latch)
        self.DeclareVectorOutputPort("inspect_tcp", 3, self._out)

    def _latch(self, context: Context, xd) -> None:
        x = np.array(context.get_discrete_state(self._x).value())
        req = float(self._req.Eval(context)[0]) > 0.5
        if req and x[3] < 0.5:
            x[:3] = self._tcp.Eval(context)
        x[3] = 1.0 if req else 0.0
        xd.get_mutable_vector(self._x).SetFromVector(x)

    def _out(self, context: Context, out) -> None:
        x = context.get_discrete_state(self._x).value()
        if x[3] < 0.5:  # not inspecting: follow the arm (a harmless target)
            out.SetFromVector(self._tcp.Eval(context))
            return
        out.SetFromVector(x[:3] + self._R @ np.asarray(self._p.Eval(context), float))


@dataclass
class InspectionLoop:
    """What :func:`add_inspection_loop` added (the systems, for logs and tests)."""

    centring: MicroscopeCentring
    autofocus: MicroscopeAutofocus
    sequencer: CutInspectSequencer
    tcp: InspectTcp

    def inspect_status_output_port(self) -> OutputPort:
        return self.sequencer.GetOutputPort("inspect_status")

    def inspect_tcp_output_port(self) -> OutputPort:
        return self.tcp.GetOutputPort("inspect_tcp")


def add_inspection_loop(builder: DiagramBuilder, color_image: OutputPort,
                        tcp_state: OutputPort, request: OutputPort, R_cell_C: RotationMatrix,
                        centring: CentringParams | None = None, autofocus=None,
                        width: int = 640, height: int = 480, name: str = "inspect"
                        ) -> InspectionLoop:
    """Algorithms 1 + 2 and the sequencer behind ``request``, the arm target from ``p_C``."""
    centring = CentringParams() if centring is None else centring
    cen = builder.AddNamedSystem(f"{name}.centring", MicroscopeCentring(centring, width, height))
    foc = builder.AddNamedSystem(f"{name}.autofocus", MicroscopeAutofocus(autofocus, width,
                                                                          height))
    seq = builder.AddNamedSystem(f"{name}.sequencer", CutInspectSequencer(
        centring.period, width, height, record_frames=False))
    tcp = builder.AddNamedSystem(f"{name}.tcp", InspectTcp(R_cell_C, centring.period))
    add = builder.AddNamedSystem(f"{name}.p_C", Adder(2, 3))
    for s in (cen, foc, seq):
        builder.Connect(color_image, s.GetInputPort("color_image"))
    builder.Connect(request, seq.GetInputPort("request"))
    builder.Connect(seq.GetOutputPort("enable_centring"), cen.GetInputPort("enable"))
    builder.Connect(seq.GetOutputPort("enable_focus"), foc.GetInputPort("enable"))
    for s, port in ((cen, "centring"), (foc, "focus")):
        builder.Connect(s.GetOutputPort("status"), seq.GetInputPort(f"{port}_status"))
        builder.Connect(s.GetOutputPort("iterations"), seq.GetInputPort(f"{port}_iterations"))
    builder.Connect(foc.GetOutputPort("metric"), seq.GetInputPort("focus_metric"))
    builder.Connect(cen.GetOutputPort("p_C"), add.get_input_port(0))
    builder.Connect(foc.GetOutputPort("p_C"), add.get_input_port(1))
    builder.Connect(add.get_output_port(), tcp.GetInputPort("p_C"))
    builder.Connect(tcp_state, tcp.GetInputPort("tcp_state"))
    builder.Connect(request, tcp.GetInputPort("request"))
    return InspectionLoop(cen, foc, seq, tcp)


__all__ = ["INSPECT_DEFECT", "INSPECT_FOCUS_FAILED", "INSPECT_IDLE", "INSPECT_OK",
           "INSPECT_RUNNING", "InspectTcp", "InspectionLoop", "TipHosePose",
           "add_inspection_loop", "add_microscope_station", "microscope_frame"]
