"""Simulated Hand-E with the Modbus register interface (sim counterpart of ``hande_modbus``).

:class:`HandESimGripper` takes the same command vector as the hardware (rACT, rGTO, rATR, rPR,
rSP, rFR) and produces the same status vector (gACT, gGTO, gSTA, gOBJ, gFLT, gPR, gPO, gCU),
driving the two prismatic fingers of the plant (``left/right_finger_joint``, q = gap / 2 each)
through their PD desired state.

Behaviour (the register semantics of ``hande_emulator``): activation (rACT 0 -> 1) takes
``activation_time`` then gSTA = 3; with rGTO the commanded gap ramps to rPR at rSP's speed; the
force request limits the squeeze: the desired finger position never runs more than
F / kp past the measured one (kp: the fingers' PD gain), so the PD pushes with at most ~F
[N]; gOBJ = 2 when a closing finger pair stalls > 1 mm short of the target (object), 3 at the
target; rATR opens slowly (20 mm/s), fault 0x0B then 0x0F, cleared by a reset. An external
fault (sensor) can be injected through the ``fault`` input (> 0: code): the gripper performs
the same auto-release, i.e. opens to the safe state.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from .hande_modbus import STROKE, byte_to_force, byte_to_gap, byte_to_speed

RELEASE_SPEED = 0.020  # [m/s]
# discrete state layout
_GAP, _STA, _OBJ, _FLT, _T_ACT, _REL, _MOVED = range(7)


class HandESimGripper(LeafSystem):
    """Register-level Hand-E on the plant's fingers (module docstring).

    Inputs: ``command`` (6,), ``finger_state`` (4,) [q_l, q_r, v_l, v_r] [m, m/s],
    ``fault`` (1,) external fault code (optional; unconnected = none).
    Outputs: ``finger_desired_state`` (4,) [q_l, q_r, 0, 0] for the plant's PD actuators,
    ``status`` (8,).

    Args: period [s] of the update; kp [N/m] finger PD gain; activation_time [s].
    """

    def __init__(self, period: float = 0.002, kp: float = 2.0e4,
                 activation_time: float = 0.05) -> None:
        super().__init__()
        self._dt, self._kp, self._t_act = float(period), float(kp), float(activation_time)
        self._cmd = self.DeclareVectorInputPort("command", 6)
        self._x = self.DeclareVectorInputPort("finger_state", 4)
        self._fault = self.DeclareVectorInputPort("fault", 1)
        x0 = np.array([STROKE, 0, 0, 0, 0, 0, 0], float)
        self._s = self.DeclareDiscreteState(BasicVector(x0))
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._update)
        self.DeclareVectorOutputPort("finger_desired_state", 4, self._desired,
                                     prerequisites_of_calc={self.all_sources_ticket()})
        self.DeclareVectorOutputPort("status", 8, self._status,
                                     prerequisites_of_calc={self.all_sources_ticket()})

    def _inputs(self, context: Context) -> tuple[np.ndarray, np.ndarray, int]:
        cmd = np.asarray(self._cmd.Eval(context), float)
        x = np.asarray(self._x.Eval(context), float)
        fault = int(self._fault.Eval(context)[0]) if self._fault.HasValue(context) else 0
        return cmd, x, fault

    def _update(self, context: Context, state: DiscreteValues) -> None:
        s = np.array(context.get_discrete_state(self._s).value())
        cmd, x, ext = self._inputs(context)
        act, gto, atr = cmd[0] > 0.5, cmd[1] > 0.5, cmd[2] > 0.5
        gap_meas = x[0] + x[1]
        if not act:
            s[_STA] = s[_OBJ] = s[_T_ACT] = s[_REL] = s[_MOVED] = 0
            if s[_FLT] in (0x05, 0x07, 0x0B, 0x0F):
                s[_FLT] = 0
            s[_GAP] = gap_meas
        elif atr or ext > 0 or s[_REL]:
            s[_REL], s[_STA] = 1, 0
            if ext > 0 and s[_FLT] == 0:
                s[_FLT] = 0x0B
            s[_GAP] = min(STROKE, max(s[_GAP], gap_meas) + RELEASE_SPEED * self._dt)
            done = gap_meas >= STROKE - 5e-4
            s[_FLT] = 0x0F if done else 0x0B
            s[_OBJ] = 3 if done else 0
        elif s[_STA] != 3:
            s[_STA] = 1
            s[_T_ACT] += self._dt
            s[_GAP] = STROKE
            if s[_T_ACT] >= self._t_act:
                s[_STA], s[_OBJ] = 3, 3
            if gto and s[_FLT] == 0:
                s[_FLT] = 0x05
        else:
            if s[_FLT] == 0x05:
                s[_FLT] = 0
            if gto:
                target = byte_to_gap(cmd[3])
                step = byte_to_speed(cmd[4]) * self._dt
                g = s[_GAP]
                s[_GAP] = max(target, g - step) if target < g else min(target, g + step)
                v = abs(x[2] + x[3])
                if abs(gap_meas - target) < 5e-4 and v < 2e-3:
                    s[_OBJ] = 3
                elif target < gap_meas - 1e-3 and v < 1e-3 and s[_GAP] <= target + 1e-9:
                    s[_OBJ] = 2 if s[_MOVED] else s[_OBJ]
                else:
                    s[_OBJ] = 0
                    s[_MOVED] = 1
        state.set_value(self._s, s)

    def _desired(self, context: Context, out: BasicVector) -> None:
        s = context.get_discrete_state(self._s).value()
        cmd, x, _ = self._inputs(context)
        q = 0.5 * s[_GAP]
        if s[_STA] == 3 and not s[_REL]:
            # force limit: at most F / kp past the measured position (per finger)
            lim = byte_to_force(cmd[5]) / self._kp
            q_l, q_r = max(q, x[0] - lim), max(q, x[1] - lim)
        else:
            q_l = q_r = q
        out.SetFromVector([q_l, q_r, 0.0, 0.0])

    def _status(self, context: Context, out: BasicVector) -> None:
        s = context.get_discrete_state(self._s).value()
        cmd, x, _ = self._inputs(context)
        gap = x[0] + x[1]
        po = int(np.clip(round(255 * (1 - gap / STROKE)), 0, 255))
        q_d = 0.5 * s[_GAP]
        force = max(0.0, self._kp * ((x[0] - q_d) + (x[1] - q_d)) / 2) if s[_STA] == 3 else 0
        cur = int(np.clip(round(min(force, byte_to_force(cmd[5])) / 185.0 * 60), 0, 255))
        out.SetFromVector([float(cmd[0] > 0.5), float(cmd[1] > 0.5), s[_STA], s[_OBJ], s[_FLT],
                           cmd[3], po, cur])
