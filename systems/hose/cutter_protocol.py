"""The hose cutter: its mechanics (Eq. 1.10) and the line protocol between the cell and its
Arduino Uno (thesis Sec. 1.3.4, Fig. 1.20).

Mechanics. A NEMA 17 stepper (1.8 deg step angle: 200 full steps per revolution) drives, through
a TB6600 driver, a lead screw SFK0801 (8 mm diameter, 1 mm lead) that moves the blade cart on a
linear sled; an endstop at the sled's near end (position 0) homes it. Eq. 1.10:

    steps_mm = steps_rot * driver_microsteps / screw_pitch = 200 * 8 / 1 mm = 1600 steps/mm

The thesis names the motor and the screw but not the TB6600's microstep setting; 8 (DIP switches
S1-S3 = ON, OFF, ON... "1/8") is the stated choice here (:class:`CutterParams` takes others).
Positions on the wire are in mm (3 decimals) and in steps; everywhere else in URA in metres.

Line protocol (ASCII, 115200 8N1, one request -> one reply, both ended by ``\\n``)::

    request  = SEQ " " VERB [" " ARG] "*" CK "\\n"
    reply    = SEQ " " WORD {" " FIELD} "*" CK "\\n"

``SEQ`` is a decimal sequence number 1..255 (the host counts up and wraps to 1; the reply carries
the request's SEQ), ``CK`` two upper-case hex digits: the XOR of every byte before the ``*``.
Requests (verbs):

``HOME``
    start homing: move towards the endstop at the homing feed until it triggers; position := 0.
``MOVE <mm>``
    start a move of the blade to the absolute position <mm> (0 .. stroke, e.g. ``MOVE 12.500``).
``CUT``
    start one cut stroke: from the current position to the cut-through position and back.
``STATUS``
    report: ``ST <pos_steps> <homed 0|1> <busy 0|1> <fault> <cuts>``.
``STOP``
    stop at once (the safe state); ``CLEAR``: clear a latched fault (homing is needed again).

Replies: ``OK`` (accepted; HOME/MOVE/CUT run in the background, STATUS shows ``busy``), ``ST ...``
(to STATUS), ``ERR <code>``: ``BADCK`` (checksum), ``BADCMD`` (unknown verb, bad argument),
``NOTHOMED`` (MOVE/CUT before homing), ``RANGE`` (MOVE outside the stroke), ``BUSY`` (a motion
runs), ``FAULT`` (a fault is latched: CLEAR first). Board fault codes in ``ST``: 0 none, 1 stall
(the cart stopped moving under a step train: the board's stall input, e.g. the cart encoder or
the TB6600 alarm line, tripped; the position is lost, ``homed`` drops), 2 endstop not found
(homing ran the whole stroke plus 5 mm without the endstop). A latched fault stops the motor.

Retransmission: a request that got no valid reply is sent again with the same SEQ; the board
answers a repeated SEQ with its stored reply instead of executing it twice, so a garbled ``OK``
to ``CUT`` never makes two cuts. Example (STATUS as the 7th request after homing)::

    host  -> b"7 STATUS*03\\n"
    board -> b"7 ST 0 1 0 0 0*01\\n"
"""

from __future__ import annotations

import math
from dataclasses import dataclass

BAUDRATE = 115200
FAULT_NONE, FAULT_STALL, FAULT_ENDSTOP = 0, 1, 2
BOARD_FAULT_NAMES = {FAULT_NONE: "none", FAULT_STALL: "stall",
                     FAULT_ENDSTOP: "endstop not found"}
ERROR_CODES = ("BADCK", "BADCMD", "NOTHOMED", "RANGE", "BUSY", "FAULT")
VERBS = ("HOME", "MOVE", "CUT", "STATUS", "STOP", "CLEAR")


@dataclass(frozen=True)
class CutterParams:
    """The cutter's mechanics (module docstring). Lengths [m], speeds [m/s]."""

    steps_per_rev: int = 200  # NEMA 17, 1.8 deg step angle
    microsteps: int = 8  # TB6600 setting (stated choice)
    screw_lead: float = 0.001  # [m] SFK0801 lead
    stroke: float = 0.030  # [m] sled travel from the endstop
    cut_position: float = 0.028  # [m] the blade has passed through the hose here
    feed: float = 0.0025  # [m/s] moves and cuts (4000 steps/s, an Uno's AccelStepper limit)
    homing_feed: float = 0.002  # [m/s]

    def __post_init__(self) -> None:
        for name in ("screw_lead", "stroke", "feed", "homing_feed"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"CutterParams.{name} must be > 0, got {v!r}")
        if self.steps_per_rev <= 0 or self.microsteps <= 0:
            raise ValueError("CutterParams: steps_per_rev and microsteps must be > 0")
        if not 0 < self.cut_position <= self.stroke:
            raise ValueError(f"CutterParams.cut_position {self.cut_position!r} m outside "
                             f"(0, stroke = {self.stroke!r} m]")

    @property
    def steps_per_mm(self) -> float:
        """Eq. 1.10: steps_rot * driver_microsteps / screw_pitch [steps/mm]."""
        return steps_per_mm(self.steps_per_rev, self.microsteps, self.screw_lead * 1e3)

    def to_steps(self, position: float) -> int:
        """[m] -> steps (rounded to the nearest microstep)."""
        return int(round(position * 1e3 * self.steps_per_mm))

    def to_metres(self, steps: float) -> float:
        return float(steps) / self.steps_per_mm * 1e-3


def steps_per_mm(steps_rot: int, driver_microsteps: int, screw_pitch_mm: float) -> float:
    """Eq. 1.10: steps_mm = steps_rot x driver_microsteps / screw_pitch [mm]."""
    if not (steps_rot > 0 and driver_microsteps > 0 and screw_pitch_mm > 0):
        raise ValueError("steps_per_mm: every factor must be > 0")
    return steps_rot * driver_microsteps / float(screw_pitch_mm)


def checksum(body: bytes) -> int:
    """XOR of the bytes before ``*`` (module docstring)."""
    ck = 0
    for byte in body:
        ck ^= byte
    return ck


def encode(seq: int, word: str, *fields: str) -> bytes:
    """One line: ``SEQ WORD FIELD... *CK\\n`` (ASCII)."""
    if not 0 <= seq <= 255:
        raise ValueError(f"sequence number {seq!r} outside 0..255")
    body = " ".join((str(seq), word, *fields)).encode("ascii")
    return body + b"*%02X\n" % checksum(body)


class FrameError(ValueError):
    """A line that is not a valid frame (the message says why)."""


def decode(line: bytes) -> tuple[int, list[str]]:
    """(SEQ, [WORD, FIELD...]) of one line; FrameError on a bad checksum or layout."""
    raw = line.rstrip(b"\r\n")
    star = raw.rfind(b"*")
    if star < 0 or len(raw) - star != 3:
        raise FrameError(f"no '*CK' checksum at the end of {line!r}")
    body, ck = raw[:star], raw[star + 1:]
    try:
        want = int(ck, 16)
    except ValueError:
        raise FrameError(f"checksum {ck!r} is not hex in {line!r}") from None
    if checksum(body) != want:
        raise FrameError(f"checksum mismatch in {line!r}: computed {checksum(body):02X}")
    try:
        tokens = body.decode("ascii").split()
    except UnicodeDecodeError:
        raise FrameError(f"non-ASCII bytes in {line!r}") from None
    if len(tokens) < 2 or not tokens[0].isdigit():
        raise FrameError(f"expected 'SEQ WORD ...' in {line!r}")
    return int(tokens[0]), tokens[1:]
