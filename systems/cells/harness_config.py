"""Wire-harness cell configuration (thesis Sec. 1.2.3, 1.2.5): the production data the robot
programs are derived from, read from one YAML file and validated.

The thesis derives every trajectory from configuration files holding the clip and holder frames
(from the harness CAD, Fig. 1.9), the wire data (pins, pitch, length) and the operation sequence
(the pipeline of Sec. 1.2.5). Schema (SI units: metres; angles in degrees where the key says so)::

    name: thesis_three_branch
    bench: {xyz: [x, y, z], rpy_deg: [r, p, y]}     # workbench frame in the world
    holders:                                        # snap-fit connector holders, in the bench frame
      H6: {type: pin6, xyz: [...], rpy_deg: [...]}  # x: pull (locking) direction, z: up
    clips:                                          # routing clips, in the bench frame
      C1: {xyz: [...], rpy_deg: [...]}              # x: the cable's passage, z: the opening
    vias:                                           # optional route points between clips
      V1: {xyz: [...]}
    branches:
      B6: {connector: H6, pins: 6, pitch: 0.0025, wire_diameter: 0.0016, length: 0.6}
    sequence:                                       # executed in order
      - {op: insert, branch: B6}
      - {op: route, branch: B6, through: [C1, V1, C2], wires: all, offset: 0.0}
      - {op: push, clip: C1, side: left}
      - {op: tape, clip: C2, dx: 0.02, dz: 0.015, x_rot_deg: 30}

Holder types carry the FEA insertion forces of Sec. 1.2.2 (~15 N for the 6-pin holder, ~11 N
for the 10/11-pin holders). Every error is a :class:`HarnessConfigError` whose message names the
file and the key path (``sequence[3].through[1]: 'C9' is not a clip; clips: [...]``); all errors
of a file are reported at once. Pure Python + numpy, no Drake.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ura.systems.trajectories.quaternion import quat_from_rpy

#: Holder type -> (elastic-fin insertion force [N] from the thesis's FEA (Sec. 1.2.2), pin
#: counts it accepts, height of the connector's wire exit above the holder frame [m]:
#: assumed, the thesis gives no drawing dimension).
HOLDER_TYPES: dict[str, tuple[float, tuple[int, ...], float]] = {
    "pin6": (15.0, (6,), 0.012),
    "pin10_11": (11.0, (10, 11), 0.014),
}
OPS = ("insert", "route", "push", "tape")
SIDES = ("left", "right")


class HarnessConfigError(ValueError):
    """A harness configuration that cannot be planned; the message names file and key."""


@dataclass(frozen=True)
class Frame:
    """A pose: position [m] and wxyz quaternion, in its parent's frame (bench or world)."""

    xyz: tuple[float, float, float]
    quat: tuple[float, float, float, float]

    def rotation(self) -> np.ndarray:
        """(3, 3) rotation matrix."""
        w, x, y, z = self.quat
        return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                         [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                         [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])

    def matrix(self) -> np.ndarray:
        """(4, 4) homogeneous transform."""
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = self.rotation(), self.xyz
        return T


@dataclass(frozen=True)
class Holder:
    name: str
    type: str
    frame: Frame  # in the bench frame

    @property
    def fin_force(self) -> float:
        """[N] force to deform the elastic fins (FEA, Sec. 1.2.2)."""
        return HOLDER_TYPES[self.type][0]

    @property
    def exit_height(self) -> float:
        """[m] height of the connector's wire exit above the holder frame (assumed)."""
        return HOLDER_TYPES[self.type][2]


@dataclass(frozen=True)
class Branch:
    """One harness branch: a connector with ``pins`` wires in a flat row at ``pitch`` [m]."""

    name: str
    connector: str  # holder name
    pins: int
    pitch: float  # [m]
    wire_diameter: float  # [m]
    length: float  # [m]


@dataclass(frozen=True)
class Operation:
    """One step of the sequence; fields unused by an op keep their defaults."""

    op: str
    branch: str = ""
    through: tuple[str, ...] = ()  # route: clips and vias in order
    wires: tuple[int, int] | None = None  # route: first, last wire index (None: all)
    offset: float = 0.0  # route: lateral offset for parallel insertion [m]
    clip: str = ""  # push / tape
    side: str = "left"  # push
    dx: float = 0.0  # tape [m]
    dz: float = 0.0  # tape [m]
    x_rot_deg: float = 0.0  # tape


@dataclass(frozen=True)
class HarnessConfig:
    name: str
    source: str  # the file it was read from (for messages)
    bench: Frame  # in the world
    holders: dict[str, Holder]
    clips: dict[str, Frame]  # in the bench frame
    vias: dict[str, tuple[float, float, float]]  # in the bench frame [m]
    branches: dict[str, Branch]
    sequence: tuple[Operation, ...]


class _Errors:
    def __init__(self, source: str) -> None:
        self.source, self.items = source, []

    def add(self, key: str, message: str) -> None:
        self.items.append(f"{key}: {message}")

    def raise_if_any(self) -> None:
        if self.items:
            raise HarnessConfigError(f"{self.source}: " + "; ".join(self.items))


def _vec(err: _Errors, key: str, value: Any, n: int = 3) -> tuple[float, ...] | None:
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        err.add(key, f"expected {n} numbers, got {value!r}")
        return None
    if len(out) != n or not all(math.isfinite(v) for v in out):
        err.add(key, f"expected {n} finite numbers, got {value!r}")
        return None
    return out


def _frame(err: _Errors, key: str, spec: Any, rotation: bool = True,
           extra: frozenset[str] = frozenset()) -> Frame | None:
    """A frame {xyz, rpy_deg} (``rotation=False``: {xyz} only); ``extra``: other keys the
    caller reads (a holder's ``type``); any other key is an error."""
    if not isinstance(spec, dict):
        err.add(key, f"expected a mapping with xyz{' and rpy_deg' if rotation else ''}, got "
                f"{spec!r}")
        return None
    unknown = set(spec) - {"xyz", *(("rpy_deg",) if rotation else ()), *extra}
    if unknown:
        err.add(key, f"unknown keys {sorted(unknown)}")
    xyz = _vec(err, f"{key}.xyz", spec.get("xyz"))
    rpy = _vec(err, f"{key}.rpy_deg", spec.get("rpy_deg", [0, 0, 0])) if rotation else (0, 0, 0)
    if xyz is None or rpy is None:
        return None
    q = quat_from_rpy(np.radians(rpy))
    return Frame(xyz, tuple(float(v) for v in q))  # type: ignore[arg-type]


def _section(err: _Errors, doc: dict, key: str, kind: type = dict) -> Any:
    """The top-level section ``key`` if it is a ``kind`` (dict: a mapping of named items,
    list: the sequence); else the error, naming the key, and an empty one."""
    value = doc.get(key)
    if value is None:
        return kind()
    if not isinstance(value, kind):
        what = "a mapping of names to items" if kind is dict else "a list"
        err.add(key, f"expected {what}, got {type(value).__name__} {value!r}")
        return kind()
    return value


def _number(err: _Errors, key: str, value: Any, *, positive: bool = False,
            integer: bool = False) -> float | None:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if ok and integer and float(value) != int(value):
        ok = False
    if not ok or (positive and value <= 0):
        kind = "integer" if integer else "number"
        err.add(key, f"expected a {'positive ' if positive else ''}{kind}, got {value!r}")
        return None
    return float(value)


def load_harness_config(path: str | Path) -> HarnessConfig:
    """Read and validate a harness configuration file (module docstring)."""
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise HarnessConfigError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    except yaml.YAMLError as exc:
        raise HarnessConfigError(f"{path}: not valid YAML: {exc}") from exc
    return parse_harness_config(doc, str(path))


def parse_harness_config(doc: Any, source: str = "<config>") -> HarnessConfig:
    """Validate an already-parsed document (``source`` names it in messages)."""
    err = _Errors(source)
    if not isinstance(doc, dict):
        raise HarnessConfigError(f"{source}: expected a mapping at the top level")
    unknown = set(doc) - {"name", "bench", "holders", "clips", "vias", "branches", "sequence"}
    if unknown:
        err.add("<top>", f"unknown keys {sorted(unknown)}")
    for key in ("bench", "holders", "clips", "branches", "sequence"):
        if key not in doc:
            err.add(key, "missing")
    err.raise_if_any()
    bench = _frame(err, "bench", doc["bench"])
    holders = {}
    for name, spec in _section(err, doc, "holders").items():
        f = _frame(err, f"holders.{name}", spec, extra=frozenset({"type"}))
        typ = spec.get("type") if isinstance(spec, dict) else None
        if typ not in HOLDER_TYPES:
            err.add(f"holders.{name}.type", f"{typ!r} is not one of {sorted(HOLDER_TYPES)}")
        elif f is not None:
            holders[name] = Holder(name, typ, f)
    clips = {name: f for name, spec in _section(err, doc, "clips").items()
             if (f := _frame(err, f"clips.{name}", spec)) is not None}
    vias = {name: f.xyz for name, spec in _section(err, doc, "vias").items()
            if (f := _frame(err, f"vias.{name}", spec, rotation=False)) is not None}
    clash = (set(clips) & set(vias)) | (set(holders) & (set(clips) | set(vias)))
    if clash:
        err.add("<names>", f"names used twice among holders, clips and vias: {sorted(clash)}")
    branches = _branches(err, _section(err, doc, "branches"), holders)
    sequence = _sequence(err, _section(err, doc, "sequence", list), branches, clips, vias)
    err.raise_if_any()
    return HarnessConfig(str(doc.get("name", Path(source).stem)), source, bench,  # type: ignore[arg-type]
                         holders, clips, vias, branches, tuple(sequence))


def _branches(err: _Errors, spec: dict, holders: dict[str, Holder]) -> dict[str, Branch]:
    out = {}
    for name, b in spec.items():
        key = f"branches.{name}"
        if not isinstance(b, dict):
            err.add(key, f"expected a mapping, got {b!r}")
            continue
        unknown = set(b) - {"connector", "pins", "pitch", "wire_diameter", "length"}
        if unknown:
            err.add(key, f"unknown keys {sorted(unknown)}")
        conn = b.get("connector")
        if conn not in holders:
            err.add(f"{key}.connector", f"{conn!r} is not a holder; holders: {sorted(holders)}")
        pins = _number(err, f"{key}.pins", b.get("pins"), positive=True, integer=True)
        pitch = _number(err, f"{key}.pitch", b.get("pitch"), positive=True)
        d = _number(err, f"{key}.wire_diameter", b.get("wire_diameter"), positive=True)
        length = _number(err, f"{key}.length", b.get("length"), positive=True)
        if None in (pins, pitch, d, length) or conn not in holders:
            continue
        if pins not in HOLDER_TYPES[holders[conn].type][1]:
            err.add(f"{key}.pins", f"{int(pins)} pins do not fit holder {conn} of type "
                    f"{holders[conn].type} (accepts {HOLDER_TYPES[holders[conn].type][1]})")
        if d > pitch:
            err.add(f"{key}.wire_diameter", f"{d} m is larger than the pitch {pitch} m")
        out[name] = Branch(name, conn, int(pins), pitch, d, length)
    return out


def _sequence(err: _Errors, spec: list, branches: dict[str, Branch], clips: dict[str, Frame],
              vias: dict) -> list[Operation]:
    out: list[Operation] = []
    inserted: set[str] = set()
    if not isinstance(spec, list) or not spec:
        err.add("sequence", "expected a non-empty list of operations")
        return out
    for i, s in enumerate(spec):
        key = f"sequence[{i}]"
        if not isinstance(s, dict) or s.get("op") not in OPS:
            err.add(f"{key}.op", f"expected one of {list(OPS)}, got "
                    f"{s.get('op') if isinstance(s, dict) else s!r}")
            continue
        op = s["op"]
        allowed = {"insert": {"branch"}, "route": {"branch", "through", "wires", "offset"},
                   "push": {"clip", "side"}, "tape": {"clip", "dx", "dz", "x_rot_deg"}}[op]
        unknown = set(s) - allowed - {"op"}
        if unknown:
            err.add(key, f"unknown keys for '{op}': {sorted(unknown)} (allowed: "
                    f"{sorted(allowed)})")
        if op in ("insert", "route"):
            b = s.get("branch")
            if b not in branches:
                err.add(f"{key}.branch", f"{b!r} is not a branch; branches: {sorted(branches)}")
                continue
            if op == "insert":
                inserted.add(b)
                out.append(Operation("insert", branch=b))
                continue
            if b not in inserted:
                err.add(f"{key}.branch", f"branch {b} is routed before its connector is "
                        "inserted (add an insert operation before)")
            out.append(_route(err, key, s, branches[b], clips, vias))
        else:
            c = s.get("clip")
            if c not in clips:
                err.add(f"{key}.clip", f"{c!r} is not a clip; clips: {sorted(clips)}")
                continue
            if op == "push":
                if s.get("side", "left") not in SIDES:
                    err.add(f"{key}.side", f"expected one of {list(SIDES)}, got {s['side']!r}")
                out.append(Operation("push", clip=c, side=s.get("side", "left")))
            else:
                vals = [_number(err, f"{key}.{k}", s.get(k, 0.0)) for k in ("dx", "dz",
                                                                            "x_rot_deg")]
                if None not in vals:
                    out.append(Operation("tape", clip=c, dx=vals[0], dz=vals[1],
                                         x_rot_deg=vals[2]))
    return out


def _route(err: _Errors, key: str, s: dict, branch: Branch, clips: dict, vias: dict,
           ) -> Operation:
    through = s.get("through")
    if not isinstance(through, list) or not through:
        err.add(f"{key}.through", "expected a non-empty list of clips / vias")
        through = []
    for j, name in enumerate(through):
        if name not in clips and name not in vias:
            err.add(f"{key}.through[{j}]", f"{name!r} is not a clip or via; clips: "
                    f"{sorted(clips)}, vias: {sorted(vias)}")
    if through and through[0] not in clips:
        err.add(f"{key}.through[0]", "a route starts at a clip")
    wires = s.get("wires", "all")
    span = None
    if wires != "all":
        ok = (isinstance(wires, list) and len(wires) == 2
              and all(isinstance(w, int) and not isinstance(w, bool) for w in wires)
              and 0 <= wires[0] <= wires[1] < branch.pins)
        if not ok:
            err.add(f"{key}.wires", f"expected 'all' or [first, last] wire indices in "
                    f"[0, {branch.pins - 1}], got {wires!r}")
        else:
            span = (wires[0], wires[1])
    offset = _number(err, f"{key}.offset", s.get("offset", 0.0))
    return Operation("route", branch=branch.name, through=tuple(through), wires=span,
                     offset=offset or 0.0)


__all__ = ["HOLDER_TYPES", "Branch", "Frame", "HarnessConfig", "HarnessConfigError", "Holder",
           "Operation", "load_harness_config", "parse_harness_config"]
