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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem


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


__all__ = ["Gripper2FG7", "Gripper2FG7Params"]
