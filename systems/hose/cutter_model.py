"""The simulated cutter: the board's behaviour of ``cutter_protocol`` as pure functions.

:class:`CutterModelState` is an immutable value (kept in a Drake Context by
:class:`~ura.systems.hose.cutter.CutterSystem`); :func:`advance` moves the cart for dt [s] at the
feeds of :class:`CutterParams` (continuous position, in steps), :func:`request` applies one
request (HOME, MOVE, CUT, STOP, CLEAR) with the board's refusals (``NOTHOMED``, ``RANGE``,
``BUSY``, ``FAULT``). Optional faults for the cell's failure branches: ``stall_at`` [m] (the cart
jams there: fault 1, homing lost) and ``endstop_ok = False`` (homing ends in fault 2 after
stroke + 5 mm). The physical position ``x`` and the board's counter differ until homing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from .cutter_protocol import FAULT_ENDSTOP, FAULT_NONE, FAULT_STALL, CutterParams

IDLE, HOMING, MOVING, CUT_OUT, CUT_BACK = "idle", "homing", "move", "cut_out", "cut_back"


@dataclass(frozen=True)
class CutterModelState:
    """x: physical cart position [m] from the endstop; counter: the board's position [m]."""

    x: float = 0.010
    counter: float = 0.0
    homed: bool = False
    mode: str = IDLE
    target: float = 0.0
    cut_return: float = 0.0
    homing_travel: float = 0.0  # [m] stepped while homing
    fault: int = FAULT_NONE
    cuts: int = 0
    stall_at: float | None = None
    endstop_ok: bool = True

    @property
    def busy(self) -> bool:
        return self.mode != IDLE


def _towards(s: CutterModelState, p: CutterParams, goal: float, dist: float
             ) -> tuple[CutterModelState, float]:
    """Move the counter (and the cart) towards ``goal`` by up to ``dist`` [m]; the rest."""
    d = goal - s.counter
    step = math.copysign(min(abs(d), dist), d)
    x_new = s.x + step
    if s.stall_at is not None and min(s.x, x_new) <= s.stall_at <= max(s.x, x_new) \
            and abs(s.x - s.stall_at) > 1e-12:
        moved = s.stall_at - s.x
        return replace(s, x=s.stall_at, counter=s.counter + moved, mode=IDLE,
                       fault=FAULT_STALL, homed=False), 0.0
    return replace(s, x=x_new, counter=s.counter + step), dist - abs(step)


def advance(p: CutterParams, s: CutterModelState, dt: float) -> CutterModelState:
    """The cart after dt [s] of the current motion (module docstring)."""
    if s.mode == IDLE or s.fault or dt <= 0:
        return s
    if s.mode == HOMING:
        dist = p.homing_feed * dt
        limit = p.stroke + 0.005
        if s.stall_at is not None and s.x - dist <= s.stall_at < s.x:
            moved = s.x - s.stall_at
            return replace(s, x=s.stall_at, counter=s.counter - moved, mode=IDLE,
                           homing_travel=s.homing_travel + moved, fault=FAULT_STALL)
        if s.endstop_ok and s.x - dist <= 0.0:
            return replace(s, x=0.0, counter=0.0, homed=True, mode=IDLE)
        if s.homing_travel + dist >= limit:
            return replace(s, x=max(s.x - (limit - s.homing_travel), -2e-5), mode=IDLE,
                           homing_travel=limit, fault=FAULT_ENDSTOP)
        return replace(s, x=max(s.x - dist, -2e-5), counter=s.counter - dist,
                       homing_travel=s.homing_travel + dist)
    dist = p.feed * dt
    while dist > 0 and s.mode != IDLE:
        s, dist = _towards(s, p, s.target, dist)
        if s.mode != IDLE and abs(s.counter - s.target) < 1e-12:
            if s.mode == CUT_OUT:
                s = replace(s, mode=CUT_BACK, target=s.cut_return, cuts=s.cuts + 1)
            else:
                s = replace(s, mode=IDLE)
    return s


def request(p: CutterParams, s: CutterModelState, verb: str, position: float | None = None
            ) -> tuple[CutterModelState, str | None]:
    """Apply one request; (new state, None) or (state, the board's ERR code)."""
    if verb == "STOP":
        return replace(s, mode=IDLE), None
    if verb == "CLEAR":
        return replace(s, fault=FAULT_NONE, mode=IDLE, homed=False), None
    if verb not in ("HOME", "MOVE", "CUT"):
        return s, "BADCMD"
    if s.fault:
        return s, "FAULT"
    if s.busy:
        return s, "BUSY"
    if verb == "HOME":
        return replace(s, mode=HOMING, homing_travel=0.0), None
    if not s.homed:
        return s, "NOTHOMED"
    if verb == "CUT":
        return replace(s, mode=CUT_OUT, target=p.cut_position, cut_return=s.counter), None
    if position is None or not math.isfinite(position) or not 0.0 <= position <= p.stroke:
        return s, "RANGE"
    # the board works in whole microsteps (Eq. 1.10)
    return replace(s, mode=MOVING, target=p.to_metres(p.to_steps(position))), None
