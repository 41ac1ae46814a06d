"""An emulated OnRobot 2FG7 with the warehouse's inverted adapter, behind URA's joint messages.

The 2FG7 is a one-joint robot on ``lcmt_ura_joint_*`` (``systems/hardware/lcmtypes``): the
joint is the jaw width [m] (``2fg7_jaw``), commanded in POSITION mode; the command's optional
one-entry ``torque`` array is the grip force [N] (20-140 N, default 40 N). The status reports
the jaw width (``position``), its rate (``velocity``) and, in ``torque``, the fingertip grip
force while the fingertips rest on an object (0 otherwise): a positive torque is the 2FG7's
"grip detected". The mechanics are those of
:class:`ura.systems.cells.gripper_2fg7.Gripper2FG7`: the jaws move at ``speed`` and the
closing fingertips (opening jaws) stop on an object of diameter ``object_diameter`` [m]
(a number, or a callable for an object that comes and goes; NaN: nothing there).

``python -m ura.systems.hardware.gripper2fg_emulator --lcm-url URL --object-diameter 0.003``
runs one (prints a JSON summary when done), for ``ura hw`` of the warehouse scenarios with
``app.gripper: lcm``.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable, Sequence

import numpy as np
from pydrake.lcm import DrakeLcmInterface

from ura.systems.cells.gripper_2fg7 import JAW_JOINT, Gripper2FG7Params

from .emulators import JointLcmEmulator
from .lcmtypes.lcmt_ura_joint_command import lcmt_ura_joint_command
from .lcmtypes.lcmt_ura_joint_status import lcmt_ura_joint_status

DEFAULT_FORCE_N = 40.0


class Gripper2FGLcmEmulator(JointLcmEmulator):
    """The 2FG7 + inverted adapter on LCM (module docstring)."""

    kind = "gripper_2fg7"

    def __init__(self, lcm: DrakeLcmInterface, *, command_channel: str = "2FG7_COMMAND",
                 status_channel: str = "2FG7_STATUS", name: str = "2fg7",
                 params: Gripper2FG7Params | None = None,
                 object_diameter: float | Callable[[], float] = math.nan,
                 jaw0: float | None = None, max_recorded: int = 100_000) -> None:
        p = params or Gripper2FG7Params()
        super().__init__(
            lcm, num_joints=1, command_channel=command_channel, status_channel=status_channel,
            name=name, joint_names=(JAW_JOINT,),
            q0=p.open_fingertips if jaw0 is None else jaw0, lower=0.0, upper=p.jaw_max,
            velocity_limit=p.speed, time_constant=0.0, damping=0.0, accept_mode="position",
            max_recorded=max_recorded)
        self.params = p
        self.object_diameter = object_diameter
        self.force_cmd = DEFAULT_FORCE_N
        self.gripping = False

    def diameter(self) -> float:
        d = self.object_diameter() if callable(self.object_diameter) else self.object_diameter
        return float(d)

    def _parse_command(self, msg: lcmt_ura_joint_command):
        parsed = super()._parse_command(msg)
        if isinstance(parsed, str):
            return parsed
        if msg.num_torque not in (0, 1):
            return f"grip force: the torque array has {msg.num_torque} entries, expected 0 or 1"
        if msg.num_torque == 1:
            force = float(msg.torque[0])
            if not math.isfinite(force):
                return f"grip force {force} is not finite"
            self.force_cmd = float(np.clip(force, self.params.force_min, self.params.force_max))
        return parsed

    def step(self, dt: float) -> None:
        """The jaws move towards the command at ``speed``; the fingertips stop on the object."""
        if not dt > 0:
            return
        p = self.params
        jaw = float(self.q[0])
        target = float(self.q_cmd[0]) if self.mode else jaw
        step = p.speed * dt
        new = jaw + float(np.clip(target - jaw, -step, step))
        d = self.diameter()
        contact = p.jaw_for_gap(d) if math.isfinite(d) and d > 0 else math.inf
        if new > contact >= jaw - p.contact_tol:
            new = contact
        self.gripping = abs(new - contact) <= p.contact_tol and target > contact + p.contact_tol
        self.v = np.array([(new - jaw) / dt])
        self.q = np.array([new])
        self.time += dt

    def _make_status(self, utime: int) -> lcmt_ura_joint_status:
        msg = super()._make_status(utime)
        msg.torque = [self.force_cmd / self.params.ratio if self.gripping else 0.0]
        msg.torque_commanded = [self.force_cmd]
        return msg


def main(argv: Sequence[str] | None = None) -> int:
    """Run an emulated 2FG7 for ``--duration`` seconds of wall clock."""
    from ura.systems.hardware import open_lcm

    parser = argparse.ArgumentParser(prog="python -m ura.systems.hardware.gripper2fg_emulator",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--lcm-url", default="udpm://239.255.76.67:7667?ttl=0")
    parser.add_argument("--duration", type=float, default=60.0, help="[s] wall clock")
    parser.add_argument("--rate", type=float, default=200.0, help="[Hz] status rate")
    parser.add_argument("--command-channel", default="2FG7_COMMAND")
    parser.add_argument("--status-channel", default="2FG7_STATUS")
    parser.add_argument("--object-diameter", type=float, default=math.nan,
                        help="[m] what the fingertips close on (NaN: nothing)")
    args = parser.parse_args(argv)
    emulator = Gripper2FGLcmEmulator(open_lcm(args.lcm_url),
                                     command_channel=args.command_channel,
                                     status_channel=args.status_channel,
                                     object_diameter=args.object_diameter)
    emulator.run(args.duration, args.rate)
    print(json.dumps(emulator.summary()))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
