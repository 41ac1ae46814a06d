"""The hose cutter as a Drake system, one LeafSystem for the simulated and the real cutter.

:class:`CutterSystem` talks to a backend behind one small interface (:class:`CutterBackend`):

* :class:`SimCutterBackend` - the board model of :mod:`ura.systems.hose.cutter_model`; its state
  (a frozen ``CutterModelState``) lives in the system's Context;
* :class:`SerialCutterBackend` - the real board (or ``ura.systems.hardware.cutter_emulator``)
  through :class:`~ura.systems.hose.cutter_host.CutterHost`; the board holds the mechanics, the
  Context holds the last reading. The serial port is a resource (like the Hand-E driver's),
  opened in the initialization event.

Ports. Input ``command`` (4,): [target position [m] of the blade (NaN: none; a change of more
than 1 um is a new MOVE), cut counter, home counter, clear counter] - each counter increase
requests that many cuts / one homing / one fault clear (counters, not levels, so a request held
for several ticks is made once). Output ``status`` (6,): [position [m] (the board's counter),
homed (0/1), busy (0/1), fault code, cuts done, link up (0/1)]. Fault codes
(:data:`CUTTER_FAULT_NAMES`): 0 none, 1 stall, 2 endstop not found, 3 unplugged, 4 garbled link,
5 no reply (timeout), 6 request refused (the board's ERR code in the reason).

Each tick (``period`` [s], unrestricted update): clear if asked; read the backend (the model
advances by the period); if idle and healthy, issue one pending request (home, then move, then
cut). A fault latches: pending requests are dropped, STOP is sent (the safe state: the blade
stops), and the reason names the device and the cause (:meth:`CutterSystem.fault`). A clear
request resets the latch (the board then needs homing). ``home_on_start`` queues a homing at
initialization (thesis: "after the homing procedure, the robot inserts the hose").
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from typing import Any, Protocol

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import Context, LeafSystem, State

from . import cutter_model
from .cutter_host import (
    CutterEndstopFault,
    CutterFault,
    CutterGarbledFault,
    CutterHost,
    CutterRejected,
    CutterStallFault,
    CutterTimeoutFault,
    CutterUnpluggedFault,
)
from .cutter_protocol import FAULT_ENDSTOP, FAULT_STALL, CutterParams

(CUTTER_OK, CUTTER_STALL, CUTTER_ENDSTOP, CUTTER_UNPLUGGED, CUTTER_GARBLED, CUTTER_TIMEOUT,
 CUTTER_REJECTED) = range(7)
CUTTER_FAULT_NAMES = ("none", "stall", "endstop not found", "unplugged", "garbled link",
                      "no reply", "request refused")


@dataclass(frozen=True)
class CutterReading:
    """What a backend reports: position [m], flags, the board's fault code, cuts done."""

    position: float = 0.0
    homed: bool = False
    busy: bool = False
    board_fault: int = 0
    cuts: int = 0


class CutterBackend(Protocol):
    """The interface :class:`CutterSystem` drives (module docstring).

    ``state`` is the backend's value kept in the Context (immutable or copied); methods return
    the new one. ``poll`` and ``send`` may raise :class:`CutterFault` subclasses.
    """

    name: str

    def initial_state(self) -> Any: ...

    def open(self) -> None: ...

    def poll(self, state: Any, dt: float) -> tuple[Any, CutterReading]: ...

    def send(self, state: Any, verb: str, position: float | None = None
             ) -> tuple[Any, str | None]: ...


class SimCutterBackend:
    """Simulated board (cutter_model). Args: params; start [m] physical cart position;
    stall_at [m] (a jam there), endstop_ok (False: homing fails) for the failure branches."""

    def __init__(self, params: CutterParams | None = None, start: float = 0.010,
                 stall_at: float | None = None, endstop_ok: bool = True) -> None:
        self.params = CutterParams() if params is None else params
        self.name = "simulated cutter"
        self._init = cutter_model.CutterModelState(x=start, stall_at=stall_at,
                                                   endstop_ok=endstop_ok)

    def initial_state(self) -> cutter_model.CutterModelState:
        return self._init

    def open(self) -> None:
        return None

    def poll(self, state: cutter_model.CutterModelState, dt: float
             ) -> tuple[cutter_model.CutterModelState, CutterReading]:
        s = cutter_model.advance(self.params, state, dt)
        return s, CutterReading(s.counter, s.homed, s.busy, s.fault, s.cuts)

    def send(self, state: cutter_model.CutterModelState, verb: str,
             position: float | None = None) -> tuple[cutter_model.CutterModelState, str | None]:
        return cutter_model.request(self.params, state, verb, position)


class SerialCutterBackend:
    """The board over a serial port (CutterHost). Args: port; timeout [s] per try; retries."""

    def __init__(self, port: str, timeout: float = 0.3, retries: int = 2,
                 params: CutterParams | None = None) -> None:
        self.port, self.timeout, self.retries = port, timeout, retries
        self.params = CutterParams() if params is None else params
        self.name = f"cutter on {port}"
        self.host: CutterHost | None = None

    def initial_state(self) -> None:
        return None

    def open(self) -> None:
        if self.host is None:
            self.host = CutterHost(self.port, self.timeout, self.retries, self.params)

    def _host(self) -> CutterHost:
        if self.host is None:
            raise CutterUnpluggedFault(f"{self.name}: the port is not open")
        return self.host

    def poll(self, state: None, dt: float) -> tuple[None, CutterReading]:
        st = self._host().status()
        return None, CutterReading(st.position, st.homed, st.busy, st.fault, st.cuts)

    def send(self, state: None, verb: str, position: float | None = None
             ) -> tuple[None, str | None]:
        h = self._host()
        try:
            if verb == "MOVE":
                h.move_to(float(position))
            else:
                {"HOME": h.home, "CUT": h.cut, "STOP": h.stop, "CLEAR": h.clear}[verb]()
        except CutterRejected as exc:
            return None, exc.code
        return None, None

    def close(self) -> None:
        if self.host is not None:
            self.host.close()
            self.host = None


def make_cutter_backend(port: str | None = None, params: CutterParams | None = None,
                        timeout: float = 0.3, retries: int = 2, **sim: Any) -> CutterBackend:
    """The backend a scenario names: None -> :class:`SimCutterBackend` (``sim`` keywords:
    start, stall_at, endstop_ok); a serial device / emulator pty path -> SerialCutterBackend."""
    if port is None:
        return SimCutterBackend(params, **sim)
    if sim:
        raise ValueError(f"simulated-cutter options {sorted(sim)} given with a serial port")
    return SerialCutterBackend(port, timeout, retries, params)


@dataclass
class _CutterState:
    backend: Any
    reading: CutterReading = field(default_factory=CutterReading)
    handled: tuple[float, float, float] = (0.0, 0.0, 0.0)  # cut, home, clear counters seen
    pending_home: bool = False
    pending_cuts: int = 0
    pending_move: float | None = None
    last_target: float = math.nan
    fault: int = CUTTER_OK
    reason: str = ""
    link_ok: bool = True
    t_last: float = 0.0


_EXC_CODES = ((CutterStallFault, CUTTER_STALL), (CutterEndstopFault, CUTTER_ENDSTOP),
              (CutterUnpluggedFault, CUTTER_UNPLUGGED), (CutterGarbledFault, CUTTER_GARBLED),
              (CutterTimeoutFault, CUTTER_TIMEOUT), (CutterRejected, CUTTER_REJECTED))


def _fault_code(exc: CutterFault) -> int:
    for cls, code in _EXC_CODES:
        if isinstance(exc, cls):
            return code
    return CUTTER_TIMEOUT


class CutterSystem(LeafSystem):
    """The cutter (module docstring). Input ``command`` (4,); output ``status`` (6,).

    State: abstract (backend state, last reading, pending requests, latched fault + reason).
    Args: backend (SimCutterBackend / SerialCutterBackend); period [s]; home_on_start.
    """

    def __init__(self, backend: CutterBackend, period: float = 0.05,
                 home_on_start: bool = True) -> None:
        super().__init__()
        if not period > 0:
            raise ValueError(f"period must be > 0 [s], got {period!r}")
        self.backend, self._period, self._home0 = backend, float(period), bool(home_on_start)
        self._cmd = self.DeclareVectorInputPort("command", 4)
        self.DeclareAbstractState(AbstractValue.Make(_CutterState(backend.initial_state())))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, 0.0, self._tick)
        self.DeclareVectorOutputPort("status", 6, self._status,
                                     prerequisites_of_calc={self.all_state_ticket()})

    def cutter_state(self, context: Context) -> _CutterState:
        return context.get_abstract_state(0).get_value()

    def fault(self, context: Context) -> tuple[int, str]:
        """(latched fault code, reason naming the device and the cause)."""
        s = self.cutter_state(context)
        return s.fault, s.reason

    def _status(self, context: Context, out) -> None:
        s = self.cutter_state(context)
        r = s.reading
        out.SetFromVector([r.position, float(r.homed), float(r.busy), float(s.fault),
                           float(r.cuts), float(s.link_ok)])

    def _latch(self, s: _CutterState, code: int, why: str) -> None:
        if s.fault == CUTTER_OK:
            s.fault = code
            s.reason = f"{self.backend.name}: {CUTTER_FAULT_NAMES[code]}: {why}"
        s.pending_home, s.pending_cuts, s.pending_move = False, 0, None
        s.link_ok = code not in (CUTTER_UNPLUGGED, CUTTER_GARBLED, CUTTER_TIMEOUT)
        if s.link_ok:
            try:
                s.backend, _ = self.backend.send(s.backend, "STOP")
                s.reason += "; STOP sent"
            except CutterFault as exc:
                s.reason += f"; STOP could not be sent ({exc})"

    def _initialize(self, context: Context, state: State) -> None:
        s = copy.copy(self.cutter_state(context))
        s.t_last = context.get_time()
        s.pending_home = self._home0
        try:
            self.backend.open()
        except CutterFault as exc:
            self._latch(s, CUTTER_UNPLUGGED, str(exc))
        state.get_mutable_abstract_state(0).set_value(s)

    def _requests(self, s: _CutterState, cmd) -> bool:
        """Counters and target -> pending requests; whether a clear was asked."""
        target, cut_n, home_n, clear_n = (float(x) for x in cmd)
        h_cut, h_home, h_clear = s.handled
        if cut_n > h_cut:
            s.pending_cuts += int(round(cut_n - h_cut))
        if home_n > h_home:
            s.pending_home = True
        if math.isfinite(target) and not abs(target - s.last_target) <= 1e-6:
            s.pending_move, s.last_target = target, target
        s.handled = (max(cut_n, h_cut), max(home_n, h_home), max(clear_n, h_clear))
        return clear_n > h_clear

    def _tick(self, context: Context, state: State) -> None:
        s = copy.copy(self.cutter_state(context))
        t = context.get_time()
        dt, s.t_last = t - s.t_last, t
        clear = self._requests(s, self._cmd.Eval(context))
        try:
            if clear:
                s.backend, _ = self.backend.send(s.backend, "CLEAR")
                s.fault, s.reason, s.link_ok = CUTTER_OK, "", True
            s.backend, s.reading = self.backend.poll(s.backend, dt)
            s.link_ok = True
            if s.reading.board_fault and s.fault == CUTTER_OK:
                code = {FAULT_STALL: CUTTER_STALL, FAULT_ENDSTOP: CUTTER_ENDSTOP}.get(
                    s.reading.board_fault, CUTTER_REJECTED)
                self._latch(s, code, f"board fault {s.reading.board_fault} at "
                            f"{s.reading.position * 1e3:.3f} mm")
            elif s.fault == CUTTER_OK and not s.reading.busy and not s.reading.board_fault:
                self._issue(s)
        except CutterFault as exc:
            if s.fault == CUTTER_OK:
                self._latch(s, _fault_code(exc), str(exc))
            s.link_ok = not isinstance(exc, (CutterUnpluggedFault, CutterGarbledFault,
                                             CutterTimeoutFault))
        state.get_mutable_abstract_state(0).set_value(s)

    def _issue(self, s: _CutterState) -> None:
        if s.pending_home:
            verb, pos = "HOME", None
        elif s.pending_move is not None:
            verb, pos = "MOVE", s.pending_move
        elif s.pending_cuts > 0:
            verb, pos = "CUT", None
        else:
            return
        s.backend, err = self.backend.send(s.backend, verb, pos)
        if verb == "HOME":
            s.pending_home = False
        elif verb == "MOVE":
            s.pending_move = None
        else:
            s.pending_cuts -= 1
        if err is not None:
            self._latch(s, CUTTER_REJECTED, f"{verb} refused: {err}")
            return
        s.reading = CutterReading(s.reading.position, s.reading.homed if verb != "HOME"
                                  else False, True, 0, s.reading.cuts)


__all__ = ["CUTTER_FAULT_NAMES", "CutterBackend", "CutterReading", "CutterSystem",
           "SerialCutterBackend", "SimCutterBackend", "make_cutter_backend"]
