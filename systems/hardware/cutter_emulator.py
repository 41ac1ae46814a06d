"""An emulated hose-cutter Arduino Uno (NEMA 17 + TB6600 + lead screw) on a pseudo-terminal.

Written from the protocol description in ``ura.systems.hose.cutter_protocol`` (module
docstring), independently of the host code: its own line parser and XOR checksum. 115200 8N1
(the pty ignores the line speed).

Emulated board: a step counter (``counter``, the board's belief) and the cart's physical position
(``x_steps``; the endstop closes at x <= 0). At power-up the counter is 0, ``homed`` false and the
cart somewhere on the sled (``start_mm``). Motions advance in real time at ``feed_mm_s`` (homing
at ``homing_mm_s``): HOME runs towards the endstop until it closes (counter := 0, homed) or until
stroke + 5 mm has been stepped (fault 2, endstop not found); MOVE runs to the target; CUT runs to
``cut_mm`` and back. Faults, injected by the test:

* :meth:`inject_stall` (``at_mm``): the cart jams when it reaches that physical position; the
  board's stall input trips: fault 1, motor stopped, ``homed`` false;
* ``endstop_ok = False``: the endstop never closes (broken wire): homing ends in fault 2;
* :meth:`unplug` / :meth:`replug`: the USB cable (the pty and its symlink go away; a replug is a
  new pty at the same path and a board reset, as an Uno resets when its port reopens);
* :meth:`garble_replies` (n): the next n replies leave with one byte flipped (line noise);
* :meth:`go_silent` (on): the board stops answering (a hung sketch).

Repeated SEQ numbers are answered with the stored reply (retransmission, no second execution).
:attr:`requests` and :attr:`replies` record the exact bytes in and out (replies as sent, i.e.
garbled ones garbled).
"""

from __future__ import annotations

import os
import select
import threading
import time

from .pty import PtyDevice

STEPS_PER_MM = 200 * 8 / 1.0  # Eq. 1.10 with the board's compiled-in constants


def _ck(body: bytes) -> bytes:
    x = 0
    for b in body:
        x ^= b
    return b"%02X" % x


class CutterEmulator(PtyDevice):
    """Emulated cutter board on a pty (module docstring). ``port``: the path the host opens.

    Args: stroke_mm, cut_mm [mm]; feed_mm_s, homing_mm_s [mm/s] (raise them to keep tests
    short); start_mm: the cart's physical position at power-up; steps_per_mm (Eq. 1.10).
    """

    THREAD_NAME = "cutter-emulator"

    def __init__(self, stroke_mm: float = 30.0, cut_mm: float = 28.0, feed_mm_s: float = 2.5,
                 homing_mm_s: float = 2.0, start_mm: float = 10.0,
                 steps_per_mm: float = STEPS_PER_MM, link_name: str = "ttyCutter") -> None:
        self.spm = float(steps_per_mm)
        self.stroke = int(round(stroke_mm * self.spm))
        self.cut_steps = int(round(cut_mm * self.spm))
        self.feed = feed_mm_s * self.spm  # [steps/s]
        self.homing_feed = homing_mm_s * self.spm
        self.start_steps = int(round(start_mm * self.spm))
        super().__init__(link_name)
        self.endstop_ok = True
        self.requests: list[bytes] = []
        self.replies: list[bytes] = []
        self._stall_at: int | None = None
        self._garble = 0
        self._silent = False
        self._lock = threading.Lock()
        self._reset_board()

    def _reset_board(self) -> None:
        self.x_steps = self.start_steps if not hasattr(self, "x_steps") else self.x_steps
        self.counter = 0
        self.homed = False
        self.fault = 0
        self.cuts = 0
        self._mode = "idle"  # idle | homing | move | cut_out | cut_back
        self._target = 0
        self._homing_stepped = 0.0
        self._cut_return = 0
        self._frac = 0.0
        self._last_seq: int | None = None
        self._last_reply = b""
        self._buf = bytearray()
        self._t_last = time.monotonic()

    # ------------------------------------------------------------------ faults
    def inject_stall(self, at_mm: float | None) -> None:
        with self._lock:
            self._stall_at = None if at_mm is None else int(round(at_mm * self.spm))

    def garble_replies(self, n: int) -> None:
        with self._lock:
            self._garble = int(n)

    def go_silent(self, on: bool = True) -> None:
        with self._lock:
            self._silent = bool(on)

    def unplug(self) -> None:
        with self._lock:
            self.link.unplug()

    def replug(self) -> None:
        with self._lock:
            self._reset_board()
            self.link.plug()

    @property
    def busy(self) -> bool:
        return self._mode != "idle"

    @property
    def position_mm(self) -> float:
        """The board's counter in mm."""
        return self.counter / self.spm

    # ------------------------------------------------------------------ mechanics
    def _advance(self, now: float) -> None:
        dt = max(0.0, now - self._t_last)
        self._t_last = now
        if self._mode == "idle" or self.fault:
            return
        rate = self.homing_feed if self._mode == "homing" else self.feed
        self._frac += rate * dt
        n = int(self._frac)
        self._frac -= n
        for _ in range(n):
            if not self._one_step():
                break

    def _one_step(self) -> bool:
        """One microstep of the current motion; False when the motion ended."""
        if self._mode == "homing":
            if self.endstop_ok and self.x_steps <= 0:
                self.counter, self.homed, self._mode = 0, True, "idle"
                return False
            if self._homing_stepped >= self.stroke + 5 * self.spm:
                self.fault, self._mode = 2, "idle"
                return False
            self._homing_stepped += 1
            self._move_cart(-1)
            return self._mode != "idle"
        if self.counter == self._target:
            if self._mode == "cut_out":
                self.cuts += 1
                self._mode, self._target = "cut_back", self._cut_return
                return True
            self._mode = "idle"
            return False
        self._move_cart(1 if self._target > self.counter else -1)
        return self._mode != "idle"

    def _move_cart(self, d: int) -> None:
        if self._stall_at is not None and self.x_steps == self._stall_at:
            self.fault, self._mode, self.homed = 1, "idle", False  # jammed: stall input trips
            return
        if d < 0 and self.x_steps <= -20:  # the hard stop behind the endstop
            return
        self.counter += d
        self.x_steps += d

    # ------------------------------------------------------------------ protocol
    def handle(self, line: bytes) -> bytes:
        """The reply to one request line (without the seq replay, see :meth:`_serve`)."""
        raw = line.rstrip(b"\r\n")
        star = raw.rfind(b"*")
        body = raw[:star] if star >= 0 else raw
        toks = body.decode("ascii", "replace").split()
        seq = toks[0] if toks and toks[0].isdigit() else "0"
        if star < 0 or raw[star + 1:] != _ck(body):
            return self._line(seq, "ERR", "BADCK")
        if len(toks) < 2:
            return self._line(seq, "ERR", "BADCMD")
        verb, args = toks[1], toks[2:]
        if verb == "STATUS" and not args:
            return self._line(seq, "ST", str(self.counter), str(int(self.homed)),
                              str(int(self.busy)), str(self.fault), str(self.cuts))
        if verb == "STOP" and not args:
            self._mode = "idle"
            return self._line(seq, "OK")
        if verb == "CLEAR" and not args:
            self.fault, self._mode, self.homed = 0, "idle", False
            return self._line(seq, "OK")
        if verb not in ("HOME", "MOVE", "CUT") or len(args) != (verb == "MOVE"):
            return self._line(seq, "ERR", "BADCMD")
        if self.fault:
            return self._line(seq, "ERR", "FAULT")
        if self.busy:
            return self._line(seq, "ERR", "BUSY")
        if verb == "HOME":
            self._mode, self._homing_stepped = "homing", 0.0
            return self._line(seq, "OK")
        if not self.homed:
            return self._line(seq, "ERR", "NOTHOMED")
        if verb == "CUT":
            self._cut_return, self._target, self._mode = self.counter, self.cut_steps, "cut_out"
            return self._line(seq, "OK")
        try:
            mm = float(args[0])
        except ValueError:
            return self._line(seq, "ERR", "BADCMD")
        target = int(round(mm * self.spm))
        if not 0 <= target <= self.stroke:
            return self._line(seq, "ERR", "RANGE")
        self._target, self._mode = target, "move"
        return self._line(seq, "OK")

    @staticmethod
    def _line(seq: str, *words: str) -> bytes:
        body = " ".join((seq, *words)).encode("ascii")
        return body + b"*" + _ck(body) + b"\n"

    def _serve(self, line: bytes) -> bytes | None:
        self.requests.append(line)
        if self._silent:
            return None
        head = line.split(b" ", 1)[0]
        seq = int(head) if head.isdigit() else None
        valid = b"*" in line and line.rstrip(b"\r\n")[-2:] == _ck(line.rstrip(b"\r\n")[:-3])
        if valid and seq is not None and seq == self._last_seq:
            reply = self._last_reply  # retransmission: the stored reply, no second execution
        else:
            reply = self.handle(line)
            if valid:
                self._last_seq, self._last_reply = seq, reply
        if self._garble > 0:
            self._garble -= 1
            k = len(reply) // 2
            reply = reply[:k] + bytes([reply[k] ^ 0x20]) + reply[k + 1:]
        return reply

    def _run(self) -> None:
        while not self._stop.is_set():
            master = self.link.master
            if master is None:
                time.sleep(0.005)
                continue
            try:
                r, _, _ = select.select([master], [], [], 0.002)
            except (OSError, ValueError):
                continue
            with self._lock:
                self._advance(time.monotonic())
                if not r or self.link.master is None:
                    continue
                try:
                    self._buf += os.read(master, 256)
                except OSError:
                    time.sleep(0.005)
                    continue
                while (nl := self._buf.find(b"\n")) >= 0:
                    line, self._buf = bytes(self._buf[:nl + 1]), self._buf[nl + 1:]
                    reply = self._serve(line)
                    if reply is not None:
                        self.replies.append(reply)
                        os.write(master, reply)


def main(argv: list[str] | None = None) -> int:
    """``python -m ura.systems.hardware.cutter_emulator``: an emulated cutter for ``ura hw``
    runs and manual tests. Prints ``{"port": ...}`` once the pty is up, then a JSON summary
    (requests, cuts, fault, position) when the duration ends or on Ctrl-C."""
    import argparse
    import json
    import math

    p = argparse.ArgumentParser(prog="python -m ura.systems.hardware.cutter_emulator",
                                description="Emulate the hose cutter's Arduino on a pty.")
    p.add_argument("--duration", type=float, default=math.inf, help="[s] wall clock")
    p.add_argument("--feed", type=float, default=2.5, help="[mm/s] moves and cuts")
    p.add_argument("--homing-feed", type=float, default=2.0, help="[mm/s]")
    p.add_argument("--start-mm", type=float, default=10.0, help="cart position at power-up")
    p.add_argument("--stall-at-mm", type=float, default=None, help="inject a jam there")
    p.add_argument("--no-endstop", action="store_true", help="the endstop never closes")
    a = p.parse_args(argv)
    if not (a.feed > 0 and a.homing_feed > 0 and a.duration > 0):
        p.error("--feed, --homing-feed and --duration must be > 0")
    emu = CutterEmulator(feed_mm_s=a.feed, homing_mm_s=a.homing_feed, start_mm=a.start_mm)
    emu.endstop_ok = not a.no_endstop
    emu.inject_stall(a.stall_at_mm)
    with emu:
        print(json.dumps({"port": emu.port}), flush=True)
        t_end = time.monotonic() + a.duration
        try:
            while time.monotonic() < t_end:
                time.sleep(min(0.1, max(0.0, t_end - time.monotonic())))
        except KeyboardInterrupt:
            pass
        print(json.dumps({"requests": len(emu.requests), "cuts": emu.cuts, "fault": emu.fault,
                          "position_mm": emu.position_mm, "homed": emu.homed}), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
