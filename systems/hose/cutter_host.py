"""Host side of the hose cutter's line protocol over pyserial (``cutter_protocol`` documents
the wire format byte by byte).

:class:`CutterHost` sends one request, waits for the reply with the same SEQ (stale replies of an
earlier, given-up request are skipped), and retries with the same SEQ on a garbled or missing
reply (the board replays its stored reply, so nothing runs twice). Every failure is a named
exception (all :class:`CutterFault`, a ``HardwareFault``):

* :class:`CutterStallFault` - the board reports fault 1 (the blade cart jammed);
* :class:`CutterEndstopFault` - fault 2 (homing found no endstop);
* :class:`CutterUnpluggedFault` - the port is gone or fails with an I/O error (USB unplugged);
* :class:`CutterGarbledFault` - ``retries + 1`` replies in a row failed their checksum/layout;
* :class:`CutterTimeoutFault` - no reply within ``timeout`` [s] per try, port still present
  (board hung or not flashed), or :meth:`CutterHost.wait_idle` ran out of time;
* :class:`CutterRejected` - the board answered ``ERR <code>`` (``code`` attribute).

No call blocks longer than ``(retries + 1) * timeout`` (``wait_idle``: its own timeout).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

import serial

from ..hardware.faults import HardwareFault
from .cutter_protocol import (
    BAUDRATE,
    BOARD_FAULT_NAMES,
    FAULT_ENDSTOP,
    FAULT_STALL,
    CutterParams,
    FrameError,
    decode,
    encode,
)


class CutterFault(HardwareFault):
    """A fault of the cutter or of its link (module docstring)."""


class CutterStallFault(CutterFault):
    """The board reported a stall (fault 1): blade cart jammed, position lost."""


class CutterEndstopFault(CutterFault):
    """The board reported that homing found no endstop (fault 2)."""


class CutterUnpluggedFault(CutterFault):
    """The serial port disappeared or failed with an I/O error."""


class CutterGarbledFault(CutterFault):
    """Replies kept failing their checksum or layout."""


class CutterTimeoutFault(CutterFault):
    """No reply in time (or a motion that did not end in time)."""


class CutterRejected(CutterFault):
    """The board refused a request: ``ERR <code>`` (code in :attr:`code`)."""

    def __init__(self, message: str, code: str) -> None:
        super().__init__(message)
        self.code = code


@dataclass(frozen=True)
class CutterStatus:
    """A decoded ``ST`` reply. position [m] (from the step count via Eq. 1.10)."""

    position: float
    steps: int
    homed: bool
    busy: bool
    fault: int
    cuts: int


class CutterHost:
    """The cutter board on a serial port (module docstring).

    Args: port (device or emulator pty path); timeout [s] per try; retries per request;
    params (steps per mm, Eq. 1.10, must match the board's).
    """

    def __init__(self, port: str, timeout: float = 0.3, retries: int = 2,
                 params: CutterParams | None = None, baudrate: int = BAUDRATE) -> None:
        self.port, self.timeout, self.retries = port, float(timeout), int(retries)
        self.params = CutterParams() if params is None else params
        self.retransmissions = 0
        self._seq = 0
        try:
            self._ser = serial.Serial(port, baudrate, timeout=self.timeout, write_timeout=1.0)
        except (serial.SerialException, OSError) as exc:
            raise CutterUnpluggedFault(f"cutter on {port}: cannot open the port ({exc})") \
                from exc

    def close(self) -> None:
        try:
            self._ser.close()
        except (serial.SerialException, OSError):
            pass

    def __enter__(self) -> CutterHost:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ transport
    def _next_seq(self) -> int:
        self._seq = self._seq % 255 + 1
        return self._seq

    def _unplugged(self, why: str) -> CutterUnpluggedFault:
        return CutterUnpluggedFault(f"cutter on {self.port}: {why}")

    def request(self, verb: str, *args: str) -> list[str]:
        """Send one request, return the reply's words after SEQ (module docstring)."""
        seq = self._next_seq()
        line = encode(seq, verb, *args)
        garbled = 0
        for attempt in range(self.retries + 1):
            try:
                if attempt:  # drop the rest of a garbled or late line, then send again
                    self.retransmissions += 1
                    self._ser.reset_input_buffer()
                self._ser.write(line)
                reply = self._read_reply(seq)
            except (serial.SerialException, OSError) as exc:
                raise self._unplugged(f"I/O error during {verb} ({exc})") from exc
            except FrameError as exc:
                garbled += 1
                last = str(exc)
                continue
            if reply is not None:
                if reply[0] == "ERR":
                    code = reply[1] if len(reply) > 1 else "?"
                    raise CutterRejected(f"cutter on {self.port}: {verb} refused: {code}", code)
                return reply
            if not os.path.exists(self.port):
                raise self._unplugged(f"the port vanished while waiting for the {verb} reply")
            last = "no reply"
        if garbled == self.retries + 1:
            raise CutterGarbledFault(f"cutter on {self.port}: {verb}: {garbled} garbled replies "
                                     f"in a row, the last: {last}")
        raise CutterTimeoutFault(f"cutter on {self.port}: {verb}: no valid reply in "
                                 f"{self.retries + 1} tries of {self.timeout:g} s ({last})")

    def _read_reply(self, seq: int) -> list[str] | None:
        """The reply words for ``seq``; None on timeout; FrameError on a garbled line."""
        deadline = time.monotonic() + self.timeout
        while (left := deadline - time.monotonic()) > 0:
            self._ser.timeout = left
            raw = self._ser.read_until(b"\n")
            if not raw:
                return None
            if not raw.endswith(b"\n"):
                return None  # a partial line at the deadline: treated as no reply
            got, words = decode(raw)
            if got == seq:
                return words
            # a stale reply to an earlier request that was given up: skip it
        return None

    def flush_input(self) -> None:
        try:
            self._ser.reset_input_buffer()
        except (serial.SerialException, OSError) as exc:
            raise self._unplugged(f"I/O error ({exc})") from exc

    # ------------------------------------------------------------------ commands
    def status(self) -> CutterStatus:
        w = self.request("STATUS")
        if w[0] != "ST" or len(w) != 6 or not all(x.lstrip("-").isdigit() for x in w[1:]):
            raise CutterGarbledFault(f"cutter on {self.port}: malformed status {w!r}")
        steps, homed, busy, fault, cuts = (int(x) for x in w[1:])
        return CutterStatus(self.params.to_metres(steps), steps, bool(homed), bool(busy),
                            fault, cuts)

    def _ok(self, verb: str, *args: str) -> None:
        w = self.request(verb, *args)
        if w != ["OK"]:
            raise CutterGarbledFault(f"cutter on {self.port}: {verb}: unexpected reply {w!r}")

    def home(self) -> None:
        """Start homing (returns when accepted; :meth:`wait_idle` waits for the end)."""
        self._ok("HOME")

    def move_to(self, position: float) -> None:
        """Start a move to ``position`` [m] (sent in mm, 3 decimals)."""
        if not (position == position and abs(position) < 1.0):  # NaN / absurd: never sent
            raise ValueError(f"cutter target {position!r} m is not a finite position")
        self._ok("MOVE", f"{position * 1e3:.3f}")

    def cut(self) -> None:
        self._ok("CUT")

    def stop(self) -> None:
        self._ok("STOP")

    def clear(self) -> None:
        self._ok("CLEAR")

    def raise_for_fault(self, st: CutterStatus) -> None:
        """Raise the named fault of a status with a board fault code."""
        if st.fault == FAULT_STALL:
            raise CutterStallFault(f"cutter on {self.port}: stall at {st.position * 1e3:.3f} mm "
                                   f"(blade cart jammed; position lost, home again)")
        if st.fault == FAULT_ENDSTOP:
            raise CutterEndstopFault(f"cutter on {self.port}: endstop not found while homing")
        if st.fault:
            raise CutterFault(f"cutter on {self.port}: board fault {st.fault} "
                              f"({BOARD_FAULT_NAMES.get(st.fault, 'unknown')})")

    def wait_idle(self, timeout: float = 30.0, poll: float = 0.02) -> CutterStatus:
        """Poll STATUS until the motion ends; the named fault if it ended in one."""
        deadline = time.monotonic() + timeout
        while True:
            st = self.status()
            self.raise_for_fault(st)
            if not st.busy:
                return st
            if time.monotonic() > deadline:
                raise CutterTimeoutFault(f"cutter on {self.port}: still moving after "
                                         f"{timeout:g} s")
            time.sleep(poll)
