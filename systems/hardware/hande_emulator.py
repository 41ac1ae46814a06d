"""An emulated Robotiq Hand-E speaking Modbus RTU on a pseudo-terminal.

Written from Robotiq's Hand-E / 2F register map, independently of the host code
(``hande_modbus.py``): its own CRC-16/MODBUS, its own frame parser. Slave id 9, 115200 8N1
(the pty ignores the line speed).

Registers (big-endian 16-bit words, two bytes each):

* output (robot -> gripper), FC16 "write multiple registers" at 0x03E8:
  byte 0 ACTION REQUEST (bit 0 rACT, bit 3 rGTO, bit 4 rATR, bit 5 rARD), bytes 1-2 reserved,
  byte 3 rPR position request (0x00 open .. 0xFF closed), byte 4 rSP speed, byte 5 rFR force.
  FC03 reads them back.
* input (gripper -> robot), FC04 "read input registers" at 0x07D0:
  byte 0 GRIPPER STATUS (bit 0 gACT, bit 3 gGTO, bits 4-5 gSTA, bits 6-7 gOBJ), byte 1
  reserved, byte 2 FAULT (low nibble gFLT), byte 3 gPR echo, byte 4 gPO position, byte 5 gCU
  current (x 10 mA).

gSTA: 0 reset / auto-release, 1 activating, 3 activation complete. gOBJ: 0 moving, 1 stopped
by contact while opening, 2 stopped by contact while closing (object detected), 3 at the
requested position. gFLT: 0x00 none, 0x05 action delayed (activation not complete), 0x07
activation bit must be set, 0x08 over temperature, 0x0A under voltage, 0x0B automatic
release in progress, 0x0C internal fault, 0x0D activation fault, 0x0E overcurrent, 0x0F
automatic release completed.

Emulated mechanics: the jaw gap [m] moves towards the request at the requested speed
(20-150 mm/s); an object of width :attr:`object_width` stops a closing motion there (gOBJ = 2,
current ~ force request); with a ``contact_force(gap) -> N`` callable instead (a compliant
object, e.g. the virtual cable of ``ura.systems.tactile.hil``) the fingers squeeze it and a
closing motion stalls where that force reaches the force request (gOBJ = 2, current ~ force),
otherwise they reach the requested position (gOBJ = 3) with the object's reaction force
reflected in the current; rATR opens slowly (20 mm/s) whatever else is asked, fault 0x0B then
0x0F, and only a reset (rACT 0 -> 1) clears it. :meth:`inject_fault` sets a fault code: a
major fault (>= 0x08) stops the fingers until a reset. Requests with a bad CRC or another
slave id get no answer (Modbus RTU); unknown function codes and addresses get exception
responses. :attr:`requests` records every frame received (bytes).
"""

from __future__ import annotations

import os
import select
import threading
import time
from collections.abc import Callable

from .pty import PtyDevice

SLAVE_ID = 9
OUT_ADDR, IN_ADDR, N_REGS = 0x03E8, 0x07D0, 3
STROKE = 0.050  # [m] jaw gap at 0x00
SPEED_RANGE = (0.020, 0.150)  # [m/s] at rSP 0x00 / 0xFF
FORCE_RANGE = (20.0, 185.0)  # [N] at rFR 0x00 / 0xFF
RELEASE_SPEED = 0.020  # [m/s]


def crc16(data: bytes) -> int:
    """CRC-16/MODBUS (poly 0xA001 reflected, init 0xFFFF); sent low byte first."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
    return crc


def _with_crc(body: bytes) -> bytes:
    c = crc16(body)
    return body + bytes([c & 0xFF, c >> 8])


class HandEEmulator(PtyDevice):
    """Emulated gripper on a pty (module docstring). ``port``: the path the host opens.

    Args:
        object_width: [m] width of a rigid object between the fingers (None: nothing).
        contact_force: ``f(gap [m]) -> [N]`` squeezing force of a compliant object (0 when
            not touching, non-increasing in the gap); None: no compliant object.
        activation_time: [s] duration of the activation sequence.
        slave_id: Modbus address.
    """

    THREAD_NAME = "hande-emulator"

    def __init__(self, object_width: float | None = None, activation_time: float = 0.3,
                 slave_id: int = SLAVE_ID, link_name: str = "ttyHandE",
                 contact_force: Callable[[float], float] | None = None) -> None:
        self.object_width = object_width
        self.contact_force = contact_force
        self.activation_time = activation_time
        self.slave_id = slave_id
        super().__init__(link_name)
        self.out_regs = bytearray(6)
        self.gap = STROKE  # [m]
        self.sta = 0
        self.obj = 0
        self.fault = 0
        self.current = 0
        self.requests: list[bytes] = []
        self.responses: list[bytes] = []
        self._act_t0: float | None = None
        self._released = False
        self._lock = threading.Lock()
        self._buf = bytearray()
        self._t_last = time.monotonic()

    def inject_fault(self, code: int) -> None:
        with self._lock:
            self.fault = int(code) & 0x0F

    # ------------------------------------------------------------------ mechanics
    @property
    def rACT(self) -> bool:
        return bool(self.out_regs[0] & 0x01)

    @property
    def rGTO(self) -> bool:
        return bool(self.out_regs[0] & 0x08)

    @property
    def rATR(self) -> bool:
        return bool(self.out_regs[0] & 0x10)

    def _step(self, now: float) -> None:
        dt = max(0.0, now - self._t_last)
        self._t_last = now
        if not self.rACT:
            self.sta, self.obj, self._act_t0, self.current = 0, 0, None, 0
            if self.fault in (0x0B, 0x0F, 0x05, 0x07):
                self.fault = 0
            self._released = False
            return
        if self.rATR or self._released:  # emergency auto-release: open slowly
            self._released = True
            self.sta, self.current = 0, 0
            self.gap = min(STROKE, self.gap + RELEASE_SPEED * dt)
            self.fault = 0x0F if self.gap >= STROKE else 0x0B
            self.obj = 3 if self.gap >= STROKE else 0
            return
        if self.sta != 3:
            if self._act_t0 is None:
                self._act_t0 = now
                self.sta = 1
            if now - self._act_t0 >= self.activation_time:
                self.sta, self.gap, self.obj = 3, STROKE, 3
            if self.rGTO and self.fault == 0:
                self.fault = 0x05
            return
        if self.fault == 0x05:
            self.fault = 0
        if self.fault >= 0x08 or not self.rGTO:
            return  # major fault: fingers stop; rGTO = 0: hold
        pr, sp, fr = self.out_regs[3], self.out_regs[4], self.out_regs[5]
        target = STROKE * (255 - pr) / 255.0
        speed = SPEED_RANGE[0] + (SPEED_RANGE[1] - SPEED_RANGE[0]) * sp / 255.0
        force = FORCE_RANGE[0] + (FORCE_RANGE[1] - FORCE_RANGE[0]) * fr / 255.0
        if self.obj in (1, 2) and self.out_regs[3] == self._obj_pr:
            return  # stays on the object until a new request
        step = speed * dt
        closing = target < self.gap
        new = max(target, self.gap - step) if closing else min(target, self.gap + step)
        w = self.object_width
        if closing and w is not None and self.gap >= w > new - 1e-12 and target < w:
            self.gap, self.obj, self._obj_pr = w, 2, pr
            self.current = self._current(force)
            return
        f = self.contact_force
        if f is not None and closing and f(new) > force:
            lo, hi = new, self.gap  # f(lo) > force >= f(hi) (hi: where the step started)
            for _ in range(30):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if f(mid) > force else (lo, mid)
            self.gap, self.obj, self._obj_pr = hi, 2, pr
            self.current = self._current(force)
            return
        self.gap = new
        squeeze = f(new) if f is not None else 0.0
        self.current = self._current(squeeze) if squeeze > 0 else (
            5 if abs(new - target) > 1e-9 else 0)
        self.obj = 3 if abs(new - target) <= 1e-9 else 0

    _obj_pr = -1

    @staticmethod
    def _current(force: float) -> int:
        """gCU (x 10 mA) for a grip force [N]: ~0.6 A at 185 N."""
        return int(round(min(force, FORCE_RANGE[1]) / FORCE_RANGE[1] * 60))

    def input_bytes(self) -> bytes:
        status = (0x01 if self.rACT else 0) | (0x08 if self.rGTO else 0) | (self.sta << 4) | (
            self.obj << 6)
        po = int(round(255 - self.gap / STROKE * 255))
        return bytes([status, 0, self.fault & 0x0F, self.out_regs[3], max(0, min(255, po)),
                      max(0, min(255, self.current))])

    # ------------------------------------------------------------------ protocol
    def handle(self, frame: bytes) -> bytes | None:
        """The response to one complete request frame (None: no answer)."""
        if len(frame) < 4 or crc16(frame[:-2]) != frame[-2] | (frame[-1] << 8):
            return None
        if frame[0] != self.slave_id:
            return None
        fc = frame[1]
        addr = (frame[2] << 8) | frame[3]
        qty = (frame[4] << 8) | frame[5] if len(frame) >= 8 else 0
        if fc == 0x10:
            if addr != OUT_ADDR or not 1 <= qty <= N_REGS or frame[6] != 2 * qty:
                return _with_crc(bytes([self.slave_id, 0x90, 0x02]))
            self.out_regs[: 2 * qty] = frame[7:7 + 2 * qty]
            return _with_crc(bytes(frame[:6]))
        if fc in (0x03, 0x04):
            base, regs = (OUT_ADDR, bytes(self.out_regs)) if fc == 0x03 else (
                IN_ADDR, self.input_bytes())
            if addr < base or addr + qty > base + N_REGS or qty < 1:
                return _with_crc(bytes([self.slave_id, fc | 0x80, 0x02]))
            data = regs[2 * (addr - base): 2 * (addr - base + qty)]
            return _with_crc(bytes([self.slave_id, fc, len(data)]) + data)
        return _with_crc(bytes([self.slave_id, fc | 0x80, 0x01]))

    def _frame_length(self) -> int | None:
        b = self._buf
        if len(b) < 2:
            return None
        if b[1] == 0x10:
            return 9 + b[6] if len(b) >= 7 else None
        return 8

    def _run(self) -> None:
        while not self._stop.is_set():
            master = self.link.master
            if master is None:
                time.sleep(0.005)
                continue
            r, _, _ = select.select([master], [], [], 0.002)
            with self._lock:
                self._step(time.monotonic())
                if not r:
                    continue
                try:
                    self._buf += os.read(master, 256)
                except OSError:
                    time.sleep(0.005)
                    continue
                while (n := self._frame_length()) is not None and len(self._buf) >= n:
                    frame, self._buf = bytes(self._buf[:n]), self._buf[n:]
                    self.requests.append(frame)
                    reply = self.handle(frame)
                    if reply is None:  # corrupted / not for us: resynchronise
                        self._buf.clear()
                        continue
                    self.responses.append(reply)
                    os.write(master, reply)
