"""An emulated serial F/T sensor on a pseudo-terminal (the far end of ``ft_sensor``).

Written from the protocol description (``$FT,seq,t_us,Fx,Fy,Fz,Tx,Ty,Tz*CS``, XOR checksum
of the bytes between ``$`` and ``*``), with its own formatter. A thread streams one line
every 1 / ``rate_hz`` s; the wrench comes from ``wrench(t_s) -> (6,)`` [N, N m] plus seeded
Gaussian noise of ``noise_std`` [N] on the forces. Fault injection: :meth:`unplug`,
:meth:`send_nan_next` (a checksummed sample with a NaN), :meth:`corrupt_next` (n lines with a
wrong checksum).
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Sequence

import numpy as np

from .pty import PtyDevice


def _xor(text: str) -> int:
    value = 0
    for ch in text.encode("ascii"):
        value ^= ch
    return value


class FtSensorEmulator(PtyDevice):
    """Emulated F/T sensor (module docstring); ``port``: the path the host opens."""

    THREAD_NAME = "ft-emulator"

    def __init__(self, wrench: Callable[[float], Sequence[float]], *, rate_hz: float = 500.0,
                 noise_std: float = 0.0, seed: int = 0, link_name: str = "ttyFT") -> None:
        if not 0 < rate_hz <= 2000:
            raise ValueError(f"rate_hz must be in (0, 2000], got {rate_hz!r}")
        self.wrench, self.rate_hz, self.noise_std = wrench, float(rate_hz), float(noise_std)
        self._rng = np.random.default_rng(seed)
        super().__init__(link_name)
        self.sent = 0
        self.error: str | None = None
        self._nan, self._corrupt = False, 0
        self._lock = threading.Lock()


    def unplug(self) -> None:
        with self._lock:
            self.link.unplug()

    def send_nan_next(self) -> None:
        with self._lock:
            self._nan = True

    def corrupt_next(self, n: int = 1) -> None:
        with self._lock:
            self._corrupt += int(n)

    def line(self, seq: int, t_s: float) -> bytes:
        w = np.asarray(self.wrench(t_s), float).copy()
        if self.noise_std > 0:
            w[:3] += self.noise_std * self._rng.standard_normal(3)
        if self._nan:
            w[2], self._nan = float("nan"), False
        body = f"FT,{seq & 0xFFFF},{int(t_s * 1e6) & 0xFFFFFFFF}," + ",".join(
            f"{v:.5f}" for v in w)
        cs = _xor(body)
        if self._corrupt:
            cs, self._corrupt = cs ^ 0x5A, self._corrupt - 1
        return f"${body}*{cs:02X}\r\n".encode("ascii")

    def _run(self) -> None:
        t0 = time.monotonic()
        period = 1.0 / self.rate_hz
        tick = 0
        while not self._stop.is_set():
            tick += 1
            with self._lock:
                master = self.link.master
                if master is not None:
                    try:
                        if self.link.host_attached():
                            os.write(master, self.line(self.sent, time.monotonic() - t0))
                            self.sent += 1
                    except OSError:
                        pass  # host went away / buffer full: the sample is lost
                    except Exception as exc:  # noqa: BLE001 - report, keep the thread alive
                        self.error = f"{type(exc).__name__}: {exc}"
            next_t = t0 + tick * period
            self._stop.wait(max(0.0, next_t - time.monotonic()))


__all__ = ["FtSensorEmulator"]
