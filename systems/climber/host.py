"""Host loop of the CM3DP on five Marlin boards (thesis Sec. 2.5, 2.7): the same
:class:`~ura.systems.climber.sequencer.ClimbSequencer` and G-code as the simulated diagram,
sent through :class:`ura.systems.hardware.marlin.MarlinBoard` (line numbers, checksums,
resends, timeouts).

Per transition: the lines go to their boards in order; a motion phase ends when every board
that got lines answers ``M400`` (its planner is empty). An insertion is run stepwise
(:attr:`HostConfig.insertion`): short moves to fixed X set-points, each to a standstill, then
``M114`` (the actual X from the stepper counts) and a current-proxy sample; coarse steps where
the plug cannot touch, 0.1 mm steps from the wall face to the cone's full engagement (the
"slow feed near the expected depth"). Above the threshold the attempt ends there (the axis is
already still; the sequencer's M410 and retract follow); the target reached without an
over-threshold sample is an insertion. The outcome is a function of positions only, not of
the link's or the host's timing (the thesis's continuous move polled every ``poll_s`` is
``insertion="continuous"``). While levelling, the sensors' accelerometer frame goes to the
sequencer.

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

from . import gcode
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
        insertion: "stepwise" (default): the insertion stroke is a sequence of short moves,
            each run to a standstill (``M400``) before ``M114`` and the current sample, so the
            samples are taken at fixed X positions: ``coarse_step_m`` apart where the plug
            cannot touch the wall, ``fine_step_m`` apart in ``fine_zone_m`` (the plug's tip at
            the face to the cone's full engagement, absolute leg X [m]). The outcome (peak,
            depth, inserted) does not depend on the host's or the boards' timing, and the
            overshoot past the threshold is bounded by one fine step on the stiffest contact
            (steps sized so that the next sample stays under ``threshold + overshoot_mA``
            at ``max_slope_mA_per_m``, the 300 N/mm wall face: ~165 mA, far from the 200 mA
            critical limit). The search is told the crossing depth (interpolated) and
            :meth:`equivalent_peak`.
            "continuous": the thesis's single ``G1`` at the insertion feed, polled every
            ``poll_s`` [s] of wall time and quick-stopped (M410) over the threshold (the
            samples, hence the peak and the stop depth, depend on the link's latency; at a
            scaled emulator clock a poll can come millimetres late).
    """

    poll_s: float = 0.01
    threshold_mA: float = 150.0
    move_timeout_s: float = 60.0
    max_resends: int = 20
    max_events: int = 20000
    insertion: str = "stepwise"
    fine_zone_m: tuple[float, float] = (0.0045, 0.0135)
    fine_step_m: float = 1.0e-4
    max_fine_step_m: float = 3.0e-4
    coarse_step_m: float = 2.0e-3
    overshoot_mA: float = 15.0
    max_slope_mA_per_m: float = 9.0e4
    stop_travel_m: float = 1.2e-4

    def __post_init__(self) -> None:
        if self.insertion not in ("stepwise", "continuous"):
            raise ValueError(f"insertion must be 'stepwise' or 'continuous', got "
                             f"{self.insertion!r}")
        if not (0.0 < self.fine_step_m <= self.max_fine_step_m <= self.coarse_step_m):
            raise ValueError("need 0 < fine_step_m <= max_fine_step_m <= coarse_step_m")

    def next_x(self, x: float, current_mA: float, target_m: float) -> float:
        """[m] next X set-point of a stepwise insertion after a sample ``current_mA`` at ``x``:
        coarse steps outside ``fine_zone_m`` (the plug cannot touch there), inside it the
        largest step that keeps the next sample under ``threshold + overshoot`` on the
        stiffest contact (``max_slope``), within [fine_step, max_fine_step]; the zone's
        edges and the target are always visited."""
        a, b = (min(max(v, 0.0), target_m) for v in self.fine_zone_m)
        if x < a - 1e-9:
            step = self.coarse_step_m
            nxt = min(x + step, a)
        elif x < b - 1e-9:
            margin = self.threshold_mA + self.overshoot_mA - current_mA
            step = min(max(margin / self.max_slope_mA_per_m, self.fine_step_m),
                       self.max_fine_step_m)
            nxt = min(x + step, b)
        else:
            nxt = x + self.coarse_step_m
        return float(min(round(nxt, 7), target_m))

    def equivalent_peak(self, xs: list[float], cur: list[float]) -> float:
        """[mA] the peak a continuous insertion would show: the threshold plus the contact's
        current slope (the last two samples) times ``stop_travel_m`` (the host's stop
        latency at the insertion feed), so the search's force term does not depend on where
        the steps fell. Used for the cost; the records keep the real samples."""
        if len(cur) < 2 or xs[-1] <= xs[-2]:
            return cur[-1]
        slope = max(0.0, (cur[-1] - cur[-2]) / (xs[-1] - xs[-2]))
        return float(min(max(self.threshold_mA + slope * self.stop_travel_m,
                             self.threshold_mA), max(cur[-1], self.threshold_mA)))

    @staticmethod
    def crossing(xs: list[float], cur: list[float], threshold: float) -> float:
        """[m] X where the current crossed ``threshold`` (linear between the last samples)."""
        if len(cur) < 2 or cur[-1] <= cur[-2]:
            return xs[-1]
        s = (threshold - cur[-2]) / (cur[-1] - cur[-2])
        return float(xs[-2] + min(max(s, 0.0), 1.0) * (xs[-1] - xs[-2]))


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
        if self.config.insertion == "continuous":
            return self._insert_continuous()
        return self._insert_stepwise()

    def _insert_stepwise(self) -> list[tuple[str, str]]:
        """The insertion as short moves to fixed X set-points (see :class:`HostConfig`)."""
        st, cfg = self.seq.state, self.seq.config
        leg = self.seq.active_leg
        assert leg is not None
        name = f"leg{leg}"
        board = self.boards[name]
        target = cfg.x_inserted
        lg = self.seq.model.leg(leg)
        limits = gcode.MoveLimits(travel_m={"X": lg.horizontal.travel})
        standoff = target - cfg.search.depth_target
        xs, cur = [], []
        peak = -math.inf
        resends0 = board.stats.resend_requests
        hc = self.config
        x_cmd = 0.0
        while x_cmd < target - 1e-9:
            x_cmd = hc.next_x(x_cmd, cur[-1] if cur else hc.threshold_mA - hc.overshoot_mA,
                              target)
            before = {b: (resends0 if b == name else self.boards[b].stats.resend_requests)
                      for b in self.boards}
            line = gcode.g1(x=float(x_cmd), feed_m_s=cfg.insert_feed, limits=limits)
            self.record.lines.append((name, line))
            cmds = [board.submit(line), board.submit("M400")]
            m114 = board.submit("M114")
            for c in cmds:
                self._wait(name, c, before)
            reply = self._wait(name, m114, before)
            pos = next((p for p in map(MarlinPosition.parse, reply) if p is not None), None)
            if pos is None:
                raise MarlinError(f"board '{name}': unreadable M114 reply {reply!r}",
                                  board=name, port=board.port)
            x = pos.x_m if pos.counts is None else pos.counts["X"] / self._steps_x(board)
            i = float(self.sensors.current_mA(leg, x, tuple(st.candidate), st.level))
            xs.append(x)
            cur.append(i)
            peak = max(peak, i)
            if not math.isfinite(i):
                self.record.attempts.append((st.level, leg, False, peak, xs, cur))
                return self.seq.on_insertion(i, False, max(0.0, x - standoff))
            if i > hc.threshold_mA:
                depth = max(0.0, hc.crossing(xs, cur, hc.threshold_mA) - standoff)
                self.record.attempts.append((st.level, leg, False, peak, xs, cur))
                return self.seq.on_insertion(hc.equivalent_peak(xs, cur), False, depth)
        self.record.attempts.append((st.level, leg, True, peak, xs, cur))
        return self.seq.on_insertion(peak, True, cfg.search.depth_target)

    def _insert_continuous(self) -> list[tuple[str, str]]:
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
                if seq.waiting_for == "insertion" and self.config.insertion == "stepwise":
                    # the stepwise insertion replaces the sequencer's single insertion move
                    name = f"leg{seq.active_leg}"
                    self.record.lines.extend(
                        (b, c) for b, c in lines if b == name and c.startswith("G1"))
                    lines = [(b, c) for b, c in lines
                             if not (b == name and c.startswith("G1"))]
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
