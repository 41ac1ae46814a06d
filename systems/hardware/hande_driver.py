"""The Hand-E over Modbus RTU as a Drake system (hardware counterpart of ``hande_sim``).

:class:`HandEModbusDriver` takes the command vector of
:class:`~ura.systems.hardware.hande_sim.HandESimGripper` (rACT, rGTO, rATR, rPR, rSP, rFR) and
outputs the same status vector (gACT, gGTO, gSTA, gOBJ, gFLT, gPR, gPO, gCU), talking to the
gripper with :class:`~ura.systems.hardware.hande_modbus.HandEModbus` in a periodic event: one
FC16 write (only when the command changed) and one FC04 status read per tick. At 115200 baud
a transaction takes ~1-2 ms on the wire, so 50 Hz (the default) leaves the event loop time.

Activation (reset, rACT = 1, wait for gSTA = 3) runs in an initialization event
(``Simulator.Initialize``), so a diagram starts with an activated gripper or with a latched
fault. Safe state: on an external fault (the ``fault`` input > 0, e.g. the tactile source's
latched code), on a gripper fault (gFLT >= 0x08, status read back each tick), or when the
gripper stops answering, the driver sends the emergency auto-release (rATR: the fingers open
slowly whatever else is commanded) once and latches the fault with a reason naming the device
and the cause; afterwards it keeps reading the status (the release progress) and ignores the
command input. ``fault`` output: 0 healthy, 1 external (sensor) fault, 2 gripper fault, 3
communication lost, 4 activation failed.

:class:`FingerToHandECommand` turns the gripper-loop controller's finger set point (the
``finger_desired_state`` the simulated bench's PD actuators take: [q_l, q_r, v_l, v_r], q =
gap / 2 per finger) into the command vector at a fixed speed and force request.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, LeafSystem, State

from .hande_modbus import (
    STROKE,
    HandECommand,
    HandEFault,
    HandEModbus,
    HandEStatus,
    force_to_byte,
    gap_to_byte,
    speed_to_byte,
)

DRIVER_OK, DRIVER_EXTERNAL, DRIVER_GRIPPER, DRIVER_COMM, DRIVER_ACTIVATION = range(5)
DRIVER_FAULT_NAMES = ("none", "external fault", "gripper fault", "communication lost",
                      "activation failed")


@dataclass
class _DriverState:
    status: np.ndarray
    fault: int = DRIVER_OK
    reason: str = ""
    released: bool = False
    written: tuple[int, ...] = ()
    transactions: int = 0
    max_tick_s: float = 0.0
    comm_errors: int = 0  # consecutive failed transactions
    comm_errors_total: int = 0


class HandEModbusDriver(LeafSystem):
    """Hand-E over Modbus RTU (module docstring).

    Inputs: ``command`` (6,) register vector; ``fault`` (1,) external fault code (> 0: release;
    unconnected = none).
    Outputs: ``status`` (8,) register vector; ``gap`` (1,) [m] measured jaw gap (gPO);
    ``fault`` (1,) latched driver fault code.
    State: abstract (last status, fault, reason, the registers last written).

    Args: port (serial device or emulator pty); period [s]; activation_timeout [s];
    timeout [s] per Modbus transaction; name for messages; max_comm_errors: failed
    transactions in a row (each retried on the next tick) that count as a lost link.
    """

    def __init__(self, port: str, period: float = 0.02, activation_timeout: float = 3.0,
                 timeout: float = 0.05, name: str = "Hand-E", max_comm_errors: int = 3
                 ) -> None:
        super().__init__()
        if not period > 0:
            raise ValueError(f"period must be > 0 [s], got {period!r}")
        self.port, self.name = port, name
        self._timeout, self._act_timeout = float(timeout), float(activation_timeout)
        # a lost or garbled reply is retried on the next ticks (a stale reply is flushed);
        # this many failures in a row mean the link is gone
        self._max_comm_errors = int(max_comm_errors)
        self.gripper: HandEModbus | None = None
        self._cmd = self.DeclareVectorInputPort("command", 6)
        self._ext = self.DeclareVectorInputPort("fault", 1)
        self._s = self.DeclareAbstractState(AbstractValue.Make(_DriverState(np.zeros(8))))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._activate)
        self.DeclarePeriodicUnrestrictedUpdateEvent(float(period), 0.0, self._tick)
        dep = {self.all_state_ticket()}
        self.DeclareVectorOutputPort("status", 8, lambda c, o: o.SetFromVector(
            self._state(c).status), prerequisites_of_calc=dep)
        self.DeclareVectorOutputPort("gap", 1, self._gap, prerequisites_of_calc=dep)
        self.DeclareVectorOutputPort("fault", 1, lambda c, o: o.SetFromVector(
            [float(self._state(c).fault)]), prerequisites_of_calc=dep)

    # ------------------------------------------------------------------ helpers
    def _state(self, context: Context) -> _DriverState:
        return context.get_abstract_state(0).get_value()

    def fault(self, context: Context) -> tuple[int, str]:
        s = self._state(context)
        return s.fault, s.reason

    def released(self, context: Context) -> bool:
        """Whether the emergency release was commanded."""
        return self._state(context).released

    def _gap(self, context: Context, out: BasicVector) -> None:
        st = self._state(context).status
        out.SetFromVector([STROKE * (255.0 - st[6]) / 255.0])

    def _label(self) -> str:
        return f"{self.name} gripper on {self.port}"

    def _release(self, s: _DriverState, code: int, why: str) -> None:
        if s.fault == DRIVER_OK:
            s.fault = code
            s.reason = f"{self._label()}: {DRIVER_FAULT_NAMES[code]}: {why}"
        if not s.released and self.gripper is not None:
            try:
                self.gripper.emergency_release()
                s.released = True
                s.reason += "; emergency auto-release commanded (fingers open slowly)"
            except HandEFault as exc:
                s.reason += f"; the auto-release could not be sent either ({exc})"

    def close(self) -> None:
        if self.gripper is not None:
            self.gripper.close()
            self.gripper = None

    # ------------------------------------------------------------------ events
    def _activate(self, context: Context, state: State) -> None:
        s = copy.deepcopy(self._state(context))
        try:
            if self.gripper is None:
                self.gripper = HandEModbus(self.port, timeout=self._timeout)
            st = self.gripper.activate(timeout=self._act_timeout)
            s.status = st.vector()
            s.written = tuple(HandECommand(rACT=1).registers())
        except HandEFault as exc:
            s.fault, s.reason = DRIVER_ACTIVATION, f"{self._label()}: activation failed: {exc}"
        state.get_mutable_abstract_state(0).set_value(s)

    def _tick(self, context: Context, state: State) -> None:
        t0 = time.perf_counter()
        s = copy.deepcopy(self._state(context))
        g = self.gripper
        if g is None or (s.fault == DRIVER_ACTIVATION):
            state.get_mutable_abstract_state(0).set_value(s)
            return
        ext = float(self._ext.Eval(context)[0]) if self._ext.HasValue(context) else 0.0
        if s.fault == DRIVER_OK and ext > 0:
            self._release(s, DRIVER_EXTERNAL, f"sensor fault code {ext:g} on the fault input")
        try:
            if s.fault == DRIVER_OK:
                cmd = HandECommand.from_vector(np.asarray(self._cmd.Eval(context), float))
                regs = tuple(cmd.registers())
                if regs != s.written:
                    g.write(cmd)
                    s.written = regs
                    s.transactions += 1
            elif not s.released:
                self._release(s, s.fault, "retrying the auto-release")
            st = g.status()
            s.transactions += 1
            s.status = st.vector()
            s.comm_errors = 0
            if s.fault == DRIVER_OK and st.major_fault:
                self._release(s, DRIVER_GRIPPER, f"fault 0x{st.gFLT:02X} ({st.fault_text})")
        except (HandEFault, ValueError) as exc:
            s.comm_errors += 1
            s.comm_errors_total += 1
            g.flush_input()
            if s.comm_errors >= self._max_comm_errors:
                self._release(s, DRIVER_COMM, f"{s.comm_errors} transactions in a row failed, "
                              f"the last: {exc}")
            elif s.written and s.fault == DRIVER_OK:
                s.written = ()  # the write may not have arrived: send it again
        s.max_tick_s = max(s.max_tick_s, time.perf_counter() - t0)
        state.get_mutable_abstract_state(0).set_value(s)

    def last_status(self, context: Context) -> HandEStatus:
        return HandEStatus.from_vector(self._state(context).status)


class FingerToHandECommand(LeafSystem):
    """Finger set point -> Hand-E command vector (module docstring).

    Input: ``finger_desired_state`` (4,) [q_l, q_r, v_l, v_r] [m, m/s] (the mean of q_l, q_r is
    used: the Hand-E moves both fingers together). Output: ``command`` (6,) = [1, 1, 0,
    rPR(gap = 2 q), rSP(speed), rFR(force)].

    Args: speed [m/s] of the jaw (20-150 mm/s), force [N] request (20-185 N).
    """

    def __init__(self, speed: float = 0.05, force: float = 20.0) -> None:
        super().__init__()
        self._sp, self._fr = speed_to_byte(speed), force_to_byte(force)
        self._u = self.DeclareVectorInputPort("finger_desired_state", 4)
        self.DeclareVectorOutputPort("command", 6, self._calc)

    def _calc(self, context: Context, out: BasicVector) -> None:
        q = np.asarray(self._u.Eval(context), float)
        gap = float(np.clip(q[0] + q[1], 0.0, STROKE)) if np.all(np.isfinite(q[:2])) else STROKE
        out.SetFromVector([1.0, 1.0, 0.0, gap_to_byte(gap), self._sp, self._fr])


__all__ = ["DRIVER_FAULT_NAMES", "FingerToHandECommand", "HandEModbusDriver"]
