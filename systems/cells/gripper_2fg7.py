"""OnRobot 2FG7 parallel gripper with the warehouse's inverted-kinematics adapter (thesis
Sec. 1.5.2), as a port-level model.

The adapter (Fig. 1.35) carries four fingers, two driven by the 2FG7 jaws and two coupled to
them, whose fingertip pairs sit 55 mm apart (the Komax release gripper's pitch). Its
kinematics is inverted: when the jaws close the fingertips open, and vice versa. With the
mirrored linkage modelled as a unit ratio, the fingertip gap is
``gap = ratio * (jaw_max - jaw)``: jaws fully open -> fingertips closed (they intersect
slightly, gap 0), jaws closed -> fingertips fully open.

2FG7 figures used (data-sheet values as stated assumptions): jaw stroke 0-38 mm, grip force
20-140 N, jaw speed 16-450 mm/s (the model moves at ``speed``, default 100 mm/s).

Ports of :class:`Gripper2FG7`:

=====================  =====  ===================================================================
``command``            in     (2,) jaw width target [m], grip force [N] (clamped to 20-140 N)
``object_diameter``    in     (1,) diameter of what is between the fingertips [m]; NaN: nothing
``status``             out    (4,) jaw width [m], fingertip gap [m], fingertip grip force [N],
                              grip detected (1.0 / 0.0)
=====================  =====  ===================================================================

State: the jaw width (one discrete state), updated every ``period``; the jaws move towards the
target at ``speed`` and stop where the fingertips meet the object (the fingertips close when
the jaws open). A grip is detected when the fingertips rest on the object and the target
still squeezes it.

On hardware ports, :func:`add_gripper_lcm` gives the same ``command`` / ``status`` ports over
URA's joint messages (a one-joint robot: the jaw width [m] in POSITION mode, the grip force
[N] in the command's one-entry ``torque`` array; the status's ``torque`` is the fingertip
grip force, positive while gripping); ``ura.systems.hardware.gripper2fg_emulator`` plays the
far end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import (
    BasicVector,
    Context,
    DiagramBuilder,
    DiscreteValues,
    InputPort,
    LeafSystem,
    OutputPort,
)

#: The joint name of the jaw on URA's joint messages.
JAW_JOINT = "2fg7_jaw"


@dataclass(frozen=True)
class Gripper2FG7Params:
    jaw_max: float = 0.038  # [m] jaw stroke
    force_min: float = 20.0  # [N]
    force_max: float = 140.0  # [N]
    speed: float = 0.10  # [m/s] jaw speed
    ratio: float = 1.0  # fingertip gap per jaw width (mirrored linkage)
    finger_pitch: float = 0.055  # [m] between the two fingertip pairs
    contact_tol: float = 0.2e-3  # [m] fingertips "on" the object

    def gap(self, jaw: float) -> float:
        """Fingertip gap [m] at jaw width ``jaw`` [m] (inverted kinematics)."""
        return self.ratio * (self.jaw_max - jaw)

    def jaw_for_gap(self, gap: float) -> float:
        """Jaw width [m] that gives the fingertip gap ``gap`` [m], within the stroke."""
        return float(np.clip(self.jaw_max - gap / self.ratio, 0.0, self.jaw_max))

    @property
    def close_fingertips(self) -> float:
        """Jaw target that closes the fingertips fully (jaws open)."""
        return self.jaw_max

    @property
    def open_fingertips(self) -> float:
        """Jaw target that opens the fingertips fully (jaws closed)."""
        return 0.0


class Gripper2FG7(LeafSystem):
    """The 2FG7 + inverted adapter (module docstring for the ports)."""

    def __init__(self, params: Gripper2FG7Params | None = None, period: float = 0.005,
                 jaw0: float | None = None) -> None:
        super().__init__()
        self.params = p = params or Gripper2FG7Params()
        self.period = period
        self._cmd = self.DeclareVectorInputPort("command", 2)
        self._obj = self.DeclareVectorInputPort("object_diameter", 1)
        self._jaw = self.DeclareDiscreteState(np.array([p.open_fingertips if jaw0 is None
                                                        else jaw0]))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("status", 4, self._status,
                                     {self.discrete_state_ticket(self._jaw),
                                      self._cmd.ticket(), self._obj.ticket()})

    def _contact_jaw(self, diameter: float) -> float:
        """Jaw width at which the closing fingertips touch an object; inf when none."""
        if not math.isfinite(diameter) or diameter <= 0:
            return math.inf
        return self.params.jaw_for_gap(diameter)

    def _update(self, context: Context, out: DiscreteValues) -> None:
        p = self.params
        jaw = float(context.get_discrete_state(self._jaw).value()[0])
        target = float(np.clip(self._cmd.Eval(context)[0], 0.0, p.jaw_max))
        step = p.speed * self.period
        new = jaw + float(np.clip(target - jaw, -step, step))
        contact = self._contact_jaw(float(self._obj.Eval(context)[0]))
        if new > contact >= jaw - p.contact_tol:  # the fingertips stop on the object
            new = contact
        out.set_value(self._jaw, [new])

    def _status(self, context: Context, out: BasicVector) -> None:
        p = self.params
        jaw = float(context.get_discrete_state(self._jaw).value()[0])
        target, force = self._cmd.Eval(context)
        contact = self._contact_jaw(float(self._obj.Eval(context)[0]))
        gripping = abs(jaw - contact) <= p.contact_tol and target > contact + p.contact_tol
        grip_force = float(np.clip(force, p.force_min, p.force_max)) / p.ratio if gripping \
            else 0.0
        out.SetFromVector([jaw, p.gap(jaw), grip_force, 1.0 if gripping else 0.0])


class Gripper2FG7CommandSender(LeafSystem):
    """``command`` (2,) (jaw width [m], force [N]) -> ``lcmt_ura_joint_command`` (POSITION,
    the force in the one-entry torque array). Non-finite commands raise CommandError."""

    def __init__(self) -> None:
        super().__init__()
        from ura.systems.hardware.lcmtypes.lcmt_ura_joint_command import lcmt_ura_joint_command

        self._cmd = self.DeclareVectorInputPort("command", 2)
        self.DeclareAbstractOutputPort(
            "lcmt_ura_joint_command", lambda: AbstractValue.Make(lcmt_ura_joint_command()),
            self._calc)

    def _calc(self, context: Context, out: AbstractValue) -> None:
        from ura.systems.hardware.joint_lcm import make_joint_command

        jaw, force = self._cmd.Eval(context)
        utime = int(round(context.get_time() * 1e6))
        msg = make_joint_command(utime, "position", np.array([jaw]), (JAW_JOINT,))
        msg.num_torque = 1
        msg.torque = [float(force)]
        out.set_value(msg)


class Gripper2FG7StatusReceiver(LeafSystem):
    """``lcmt_ura_joint_status`` -> ``status`` (4,) as :class:`Gripper2FG7`'s (jaw width [m],
    fingertip gap [m], grip force [N], grip detected). Before the first message: jaws at
    ``jaw0``, no grip."""

    def __init__(self, params: Gripper2FG7Params | None = None, channel: str = "",
                 jaw0: float = 0.0) -> None:
        super().__init__()
        from ura.systems.hardware.joint_lcm import JointStatusReceiver

        self.params = params or Gripper2FG7Params()
        self._jaw0 = jaw0
        # the joint receiver's checks (joint count, names, finite values), reused
        self._check = JointStatusReceiver(1, channel, (JAW_JOINT,))
        self._msg = self.DeclareAbstractInputPort(
            "lcmt_ura_joint_status", self._check.get_input_port().Allocate())
        self.DeclareVectorOutputPort("status", 4, self._calc, {self._msg.ticket()})

    def _calc(self, context: Context, out: BasicVector) -> None:
        msg = self._msg.Eval(context)
        inner = self._check.CreateDefaultContext()
        self._check.get_input_port().FixValue(inner, msg)
        checked = self._check.checked_message(inner)
        if checked is None:
            jaw, force = self._jaw0, 0.0
        else:
            jaw, force = float(checked.position[0]), float(checked.torque[0])
        out.SetFromVector([jaw, self.params.gap(jaw), force, 1.0 if force > 0 else 0.0])


def add_gripper_lcm(builder: DiagramBuilder, lcm, command_channel: str = "2FG7_COMMAND",
                    status_channel: str = "2FG7_STATUS", period: float = 0.005,
                    params: Gripper2FG7Params | None = None) -> tuple[InputPort, OutputPort]:
    """The 2FG7 on LCM: publisher + subscriber systems in ``builder``; returns the (command
    input, status output) ports, the same as :class:`Gripper2FG7`'s."""
    from pydrake.systems.lcm import LcmPublisherSystem, LcmSubscriberSystem

    from ura.systems.hardware.lcmtypes.lcmt_ura_joint_command import lcmt_ura_joint_command
    from ura.systems.hardware.lcmtypes.lcmt_ura_joint_status import lcmt_ura_joint_status

    p = params or Gripper2FG7Params()
    sender = builder.AddNamedSystem("gripper_2fg7.sender", Gripper2FG7CommandSender())
    pub = builder.AddNamedSystem("gripper_2fg7.publisher", LcmPublisherSystem.Make(
        command_channel, lcmt_ura_joint_command, lcm, publish_period=period,
        use_cpp_serializer=False))
    sub = builder.AddNamedSystem("gripper_2fg7.subscriber", LcmSubscriberSystem.Make(
        status_channel, lcmt_ura_joint_status, lcm, use_cpp_serializer=False))
    receiver = builder.AddNamedSystem("gripper_2fg7.receiver", Gripper2FG7StatusReceiver(
        p, status_channel, jaw0=p.open_fingertips))
    builder.Connect(sender.get_output_port(), pub.get_input_port())
    builder.Connect(sub.get_output_port(), receiver.get_input_port())
    return sender.get_input_port(), receiver.get_output_port()


__all__ = ["JAW_JOINT", "Gripper2FG7", "Gripper2FG7CommandSender", "Gripper2FG7Params",
           "Gripper2FG7StatusReceiver", "add_gripper_lcm"]
