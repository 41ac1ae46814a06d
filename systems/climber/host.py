"""Host loop of the CM3DP on five Marlin boards (thesis Sec. 2.5, 2.7): the same
:class:`~ura.systems.climber.sequencer.ClimbSequencer` and G-code as the simulated diagram,
sent through :class:`ura.systems.hardware.marlin.MarlinBoard` (line numbers, checksums,
resends, timeouts).

Per transition: the lines go to their boards in order; a motion phase ends when every board
that got lines answers ``M400`` (its planner is empty); an insertion move is watched every
``poll_s`` [s]: ``M114`` gives the actual X (stepper counts), the sensors the current proxy;
above the threshold the host quick-stops the axis (M410) and reports the attempt failed; X at
the target without an over-threshold sample is an insertion. While levelling, the sensors'
accelerometer frame goes to the sequencer.

Faults: a board that answers ``Error:``, stops answering (no ``ok`` within the link's
timeout) or asks for resends without end (``max_resends``), a hole not found within
``max_attempts``, a tilt that cannot be corrected: the sequencer records which leg and why,
every board gets ``M410`` (:meth:`MarlinBoard.quick_stop`; a faulted link already sent its
own), the state is written as JSON (``state_path``), and :func:`run_climb` returns with the
fault. ``run_climb(..., resume=True)`` on a state file continues from it.

The sensors are any object with ``current_mA(leg, x_m, candidate, level) -> float`` and
``accel() -> (3,)`` (:class:`ClimberSensorsProtocol`); in the tests they are the emulated rig
of :mod:`ura.systems.climber.rig`.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from ura.systems.hardware.marlin import (
    MarlinBoard,
    MarlinError,
    MarlinPosition,
    MarlinTimeoutError,
)

from .robot import BOARDS
from .sequencer import ClimbSequencer


class ClimberSensorsProtocol(Protocol):
    """Current proxy of a leg's horizontal actuator [mA] and the IMU frame [m/s^2]."""

    def current_mA(self, leg: int, x_m: float, candidate: tuple[float, float],
                   level: int) -> float: ...

    def accel(self) -> np.ndarray: ...


@dataclass
class HostConfig:
    """Host-loop timing (wall clock) and limits.

    Attributes:
        poll_s: [s] current / position sampling period during an insertion.
        threshold_mA: [mA] insertion stop threshold.
        move_timeout_s: [s] longest wait for a board's M400.
        max_resends: resend requests of one board within one transition before it counts
            as "resends forever" (a fault).
        max_events: transitions before giving up (a guard against a livelock).
    """

    poll_s: float = 0.01
    threshold_mA: float = 150.0
    move_timeout_s: float = 60.0
    max_resends: int = 20
    max_events: int = 20000


@dataclass
class HostRecord:
    """What the host loop saw: attempts ((level, leg, inserted, peak mA, x (S,), I (S,))),
    tilts (theta, psi) [rad] at each IMU read, lines sent, times per level."""

    attempts: list[tuple[int, int, bool, float, list[float], list[float]]] = field(
        default_factory=list)
    tilts: list[tuple[float, float]] = field(default_factory=list)
    lines: list[tuple[str, str]] = field(default_factory=list)
    level_start: dict[int, float] = field(default_factory=dict)
    level_end: dict[int, float] = field(default_factory=dict)


class _Resends(MarlinError):
    pass


def _write_json(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.replace(tmp, path)


class ClimberHost:
    """Drives ``boards`` (name -> connected :class:`MarlinBoard`) with ``seq``."""

    def __init__(self, seq: ClimbSequencer, boards: Mapping[str, MarlinBoard],
                 sensors: ClimberSensorsProtocol, config: HostConfig | None = None,
                 state_path: Path | None = None) -> None:
        missing = [b for b in BOARDS if b not in boards]
        if missing:
            raise ValueError(f"boards missing: {missing} (need {list(BOARDS)})")
        self.seq = seq
        self.boards = dict(boards)
        self.sensors = sensors
        self.config = config or HostConfig()
        self.state_path = state_path
        self.record = HostRecord()
        self._t0 = time.monotonic()

    # ------------------------------------------------------------------ sending

    def _send(self, lines: list[tuple[str, str]]) -> None:
        """Send lines in order; raise the first board fault."""
        if lines and all(cmd.strip() == "M410" for _, cmd in lines):
            self.stop_all()
            self.record.lines.extend(lines)
            return
        before = {b: self.boards[b].stats.resend_requests for b in self.boards}
        cmds = []
        for board, cmd in lines:
            if cmd.strip() == "M410":
                self.boards[board].quick_stop()
            else:
                cmds.append((board, self.boards[board].submit(cmd)))
            self.record.lines.append((board, cmd))
        for board, c in cmds:
            self._wait(board, c, before)

    def _wait(self, board: str, cmd, before: dict[str, int]) -> list[str]:
        b = self.boards[board]
        deadline = time.monotonic() + self.config.move_timeout_s
        while True:
            if b.stats.resend_requests - before[board] > self.config.max_resends:
                raise _Resends(f"board '{board}' asked for more than "
                               f"{self.config.max_resends} resends", board=board, port=b.port)
            try:
                return cmd.wait(0.05)
            except TimeoutError:
                if time.monotonic() > deadline:
                    raise MarlinTimeoutError(f"board '{board}': no ok after "
                                             f"{self.config.move_timeout_s} s", board=board,
                                             port=b.port) from None

    def _wait_moves(self, boards: set[str]) -> None:
        before = {b: self.boards[b].stats.resend_requests for b in self.boards}
        cmds = [(b, self.boards[b].submit("M400")) for b in sorted(boards)]
        for b, c in cmds:
            self._wait(b, c, before)

    def stop_all(self) -> list[str]:
        """M410 to every board (best effort); returns the boards it reached."""
        reached = []
        for name, b in self.boards.items():
            try:
                if b.fault is not None:
                    reached.append(name)  # the link sent its own M410 with the fault
                    continue
                if b.quick_stop(resync=False):
                    reached.append(name)
            except Exception:  # noqa: BLE001 - stopping must try every board
                pass
        return reached

    def _save(self) -> None:
        if self.state_path is not None:
            _write_json(self.state_path, self.seq.to_json())

    # ------------------------------------------------------------------ phases

    def _insert(self) -> list[tuple[str, str]]:
        st = self.seq.state
        leg = self.seq.active_leg
        assert leg is not None
        board = self.boards[f"leg{leg}"]
        target = self.seq.config.x_inserted
        xs, cur = [], []
        peak = -math.inf
        resends0 = board.stats.resend_requests
        while True:
            if board.stats.resend_requests - resends0 > self.config.max_resends:
                raise _Resends(f"board 'leg{leg}' asked for more than "
                               f"{self.config.max_resends} resends", board=f"leg{leg}",
                               port=board.port)
            before = {b: (resends0 if b == f"leg{leg}" else self.boards[b].stats.resend_requests)
                      for b in self.boards}
            reply = self._wait(f"leg{leg}", board.submit("M114"), before)
            pos = next((p for p in map(MarlinPosition.parse, reply) if p is not None), None)
            if pos is None:
                raise MarlinError(f"board 'leg{leg}': unreadable M114 reply {reply!r}",
                                  board=f"leg{leg}", port=board.port)
            x = pos.x_m if pos.counts is None else pos.counts["X"] / self._steps_x(board)
            i = float(self.sensors.current_mA(leg, x, tuple(st.candidate), st.level))
            xs.append(x)
            cur.append(i)
            peak = max(peak, i)
            if not math.isfinite(i) or i > self.config.threshold_mA:
                board.quick_stop()
                depth = max(0.0, x - (target - self.seq.config.search.depth_target))
                self.record.attempts.append((st.level, leg, False, peak, xs, cur))
                return self.seq.on_insertion(peak, False, depth)
            if abs(x - target) < 2e-5:
                self.record.attempts.append((st.level, leg, True, peak, xs, cur))
                return self.seq.on_insertion(peak, True, self.seq.config.search.depth_target)
            time.sleep(self.config.poll_s)

    @staticmethod
    def _steps_x(board: MarlinBoard) -> float:
        return getattr(board, "steps_per_m_x", 80000.0)

    def run(self, lines: list[tuple[str, str]]) -> dict:
        """Run from ``lines`` (the output of ``start()`` or ``resume()``) to done or fault."""
        seq = self.seq
        for _ in range(self.config.max_events):
            level = seq.state.level
            self.record.level_start.setdefault(level, time.monotonic() - self._t0)
            try:
                self._send(lines)
                touched = {b for b, _ in lines}
                wait = seq.waiting_for
                if wait is None:
                    break
                if wait == "done":
                    if touched:
                        self._wait_moves(touched)
                    lines = seq.on_done()
                elif wait == "insertion":
                    lines = self._insert()
                elif wait == "imu":
                    a = np.asarray(self.sensors.accel(), float)
                    lines = seq.on_imu(a)
                    if seq.state.tilts:
                        self.record.tilts.append(tuple(seq.state.tilts[-1]))
                    if seq.state.level != level or seq.done:
                        self.record.level_end[level] = time.monotonic() - self._t0
            except MarlinError as e:
                board = e.board if e.board in BOARDS else None
                if board is None:
                    raise
                timeout = isinstance(e, MarlinTimeoutError) or isinstance(e, _Resends)
                lines = (seq.on_board_timeout(board) if timeout and not isinstance(e, _Resends)
                         else seq.on_board_error(board, str(e)))
            self._save()
            if seq.phase == "fault":
                self._send(lines)  # M410 to every board
                self._save()
                break
        self._save()
        return {"phase": seq.phase, "fault": seq.state.fault}


def connect_boards(ports: list[str], link_config=None) -> dict[str, MarlinBoard]:
    """One connected MarlinBoard per port, in the order frame, leg1..leg4."""
    if len(ports) != len(BOARDS):
        raise ValueError(f"need {len(BOARDS)} serial ports ({', '.join(BOARDS)}), "
                         f"got {len(ports)}: {ports}")
    boards: dict[str, MarlinBoard] = {}
    try:
        for name, port in zip(BOARDS, ports, strict=True):
            b = MarlinBoard(port, name=name, config=link_config)
            b.connect()
            boards[name] = b
    except BaseException:
        for b in boards.values():
            b.close()
        raise
    return boards


def load_state(path: Path) -> str:
    """The JSON text of a saved sequencer state (checked to be JSON)."""
    text = Path(path).read_text()
    json.loads(text)
    return text
