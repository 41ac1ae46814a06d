"""Recorded joint trajectories for identification: CSV / npz files and Panda LCM logs.

A :class:`Recording` holds N samples of n joints (SI units):

* ``t`` (N,) [s], strictly increasing;
* ``q`` (N, n) [rad] joint positions, ``qd`` (N, n) [rad/s] velocities, ``tau`` (N, n) [N m]
  measured joint torques (what the thesis's Eq. 3.17 calls y_real);
* ``joint_names`` (n,) optional.

File formats (:func:`load_recording` picks by suffix; :func:`save_recording` writes both):

* **CSV** (``.csv``): one header line, then one row per sample. Columns ``t``, then for every
  joint j (its name, or 1..n) ``q_<j>``, ``qd_<j>``, ``tau_<j>`` in any order; extra columns are
  ignored. Lines starting with ``#`` are comments. Example header for two joints::

      t,q_1,q_2,qd_1,qd_2,tau_1,tau_2

* **npz** (``.npz``): arrays ``t`` (N,), ``q``, ``qd``, ``tau`` (N, n) and optionally
  ``joint_names`` (n,) strings.

* **LCM log** of a Franka Panda (``lcmt_panda_status`` as drake-franka-driver publishes it):
  :func:`read_panda_status_log` reads an LCM event log file (``lcm-logger``'s format), taking
  ``utime``, ``joint_position``, ``joint_velocity``, ``joint_torque`` from the status channel;
  :class:`PandaStatusRecorder` records the same fields live from a ``DrakeLcm`` (the LCM port
  the station's interfaces use, e.g. ``memq://`` in process or ``udpm://``).

A bad file raises :class:`RecordingFormatError` naming the file and the column (or array) at
fault. Accelerations are not recorded (a real robot measures none): :func:`estimate_acceleration`
differentiates ``qd`` with a Savitzky-Golay filter.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


class RecordingFormatError(ValueError):
    """A recording file is malformed (the message names the file and the column/array)."""


@dataclass(frozen=True)
class Recording:
    """N samples of n joints (see the module docstring for shapes and units)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    joint_names: tuple[str, ...] = field(default=())
    source: str = "<memory>"

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float).reshape(-1)
        arrays = {}
        for name in ("q", "qd", "tau"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.ndim == 1:
                a = a[:, None]
            if a.ndim != 2 or a.shape[0] != t.size:
                raise RecordingFormatError(
                    f"{self.source}: {name!r} has shape {a.shape}, expected ({t.size}, n)")
            if not np.all(np.isfinite(a)):
                row = int(np.argwhere(~np.isfinite(a))[0, 0])
                raise RecordingFormatError(f"{self.source}: {name!r} is not finite at "
                                           f"sample {row}")
            arrays[name] = a
        n = arrays["q"].shape[1]
        for name in ("qd", "tau"):
            if arrays[name].shape[1] != n:
                raise RecordingFormatError(f"{self.source}: {name!r} has "
                                           f"{arrays[name].shape[1]} joints, 'q' has {n}")
        if t.size < 2:
            raise RecordingFormatError(f"{self.source}: 't' needs at least 2 samples")
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            bad = int(np.argmax(~(np.diff(t) > 0))) + 1 if np.all(np.isfinite(t)) else -1
            raise RecordingFormatError(f"{self.source}: column 't' must be finite and "
                                       f"strictly increasing (sample {bad})")
        names = tuple(str(s) for s in self.joint_names)
        if names and len(names) != n:
            raise RecordingFormatError(f"{self.source}: {len(names)} joint names for {n} joints")
        object.__setattr__(self, "t", t)
        for name, a in arrays.items():
            object.__setattr__(self, name, a)
        object.__setattr__(self, "joint_names", names)

    @property
    def num_samples(self) -> int:
        """N."""
        return self.t.size

    @property
    def num_joints(self) -> int:
        """n."""
        return self.q.shape[1]

    def labels(self) -> list[str]:
        """The joint labels of the CSV columns (names, else 1..n)."""
        return list(self.joint_names) or [str(j + 1) for j in range(self.num_joints)]


def save_recording(rec: Recording, path: str | Path) -> Path:
    """Writes ``rec`` as CSV or npz (by the suffix of ``path``); returns the path."""
    path = Path(path)
    if path.suffix == ".npz":
        np.savez(path, t=rec.t, q=rec.q, qd=rec.qd, tau=rec.tau,
                 joint_names=np.array(rec.joint_names, dtype=str))
        return path
    if path.suffix != ".csv":
        raise ValueError(f"{path}: unknown recording format {path.suffix!r} (.csv or .npz)")
    labels = rec.labels()
    header = ["t"] + [f"{k}_{j}" for k in ("q", "qd", "tau") for j in labels]
    table = np.column_stack([rec.t, rec.q, rec.qd, rec.tau])
    with path.open("w", newline="") as f:
        f.write("# URA joint recording: t [s], q [rad], qd [rad/s], tau [N m]\n")
        writer = csv.writer(f)
        writer.writerow(header)
        writer.writerows(table.tolist())
    return path


def load_recording(path: str | Path, joint_names: Sequence[str] | None = None) -> Recording:
    """Reads a CSV or npz recording (module docstring); raises RecordingFormatError."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"recording {path} does not exist")
    if path.suffix == ".npz":
        return _load_npz(path)
    if path.suffix == ".csv":
        return _load_csv(path, joint_names)
    raise RecordingFormatError(f"{path}: unknown recording format {path.suffix!r} "
                               "(.csv or .npz)")


def _load_npz(path: Path) -> Recording:
    try:
        data = np.load(path, allow_pickle=False)
    except Exception as exc:
        raise RecordingFormatError(f"{path}: not a readable npz file ({exc})") from None
    missing = [k for k in ("t", "q", "qd", "tau") if k not in data.files]
    if missing:
        raise RecordingFormatError(f"{path}: missing array(s) {missing} "
                                   f"(has {sorted(data.files)})")
    names = tuple(data["joint_names"].tolist()) if "joint_names" in data.files else ()
    return Recording(data["t"], data["q"], data["qd"], data["tau"], names, source=str(path))


def _load_csv(path: Path, joint_names: Sequence[str] | None) -> Recording:
    with path.open(newline="") as f:
        rows = [row for row in csv.reader(f) if row and not row[0].lstrip().startswith("#")]
    if not rows:
        raise RecordingFormatError(f"{path}: empty file (no header line)")
    header = [h.strip() for h in rows[0]]
    if "t" not in header:
        raise RecordingFormatError(f"{path}: missing column 't' (header: {header})")
    if joint_names is None:
        joint_names = [h[2:] for h in header if h.startswith("q_")]
    labels = list(joint_names)
    if not labels:
        raise RecordingFormatError(f"{path}: no 'q_<joint>' columns (header: {header})")
    wanted = ["t"] + [f"{k}_{j}" for k in ("q", "qd", "tau") for j in labels]
    for col in wanted:
        if col not in header:
            raise RecordingFormatError(f"{path}: missing column {col!r} (header: {header})")
    index = [header.index(c) for c in wanted]
    table = np.empty((len(rows) - 1, len(wanted)))
    for r, row in enumerate(rows[1:]):
        for c, (i, col) in enumerate(zip(index, wanted, strict=True)):
            try:
                table[r, c] = float(row[i])
            except (IndexError, ValueError):
                value = row[i] if i < len(row) else "<missing>"
                raise RecordingFormatError(f"{path}: line {r + 2}, column {col!r}: "
                                           f"{value!r} is not a number") from None
    n = len(labels)
    names = tuple(labels) if not all(s.isdigit() for s in labels) else ()
    return Recording(table[:, 0], table[:, 1:1 + n], table[:, 1 + n:1 + 2 * n],
                     table[:, 1 + 2 * n:], names, source=str(path))


def estimate_acceleration(rec: Recording, window_s: float = 0.02, order: int = 3) -> np.ndarray:
    """qdd (N, n) [rad/s^2]: Savitzky-Golay derivative of ``qd`` over ``window_s`` [s].

    Assumes (nearly) uniform sampling (the mean step is used).
    """
    from scipy.signal import savgol_filter

    dt = float(np.mean(np.diff(rec.t)))
    window = max(order + 2, int(round(window_s / dt)) | 1)
    if window > rec.num_samples:
        raise ValueError(f"{rec.source}: {rec.num_samples} samples, shorter than the "
                         f"{window}-sample derivative window")
    return savgol_filter(rec.qd, window, order, deriv=1, delta=dt, axis=0)


def _status_to_arrays(msgs: list) -> tuple[np.ndarray, ...]:
    t = np.array([m.utime for m in msgs], dtype=float) * 1e-6
    q = np.array([m.joint_position for m in msgs], dtype=float)
    qd = np.array([m.joint_velocity for m in msgs], dtype=float)
    tau = np.array([m.joint_torque for m in msgs], dtype=float)
    return t, q, qd, tau


def read_panda_status_log(path: str | Path, channel: str = "PANDA_STATUS") -> Recording:
    """Reads the ``lcmt_panda_status`` messages of ``channel`` from an LCM log file.

    Repeated utimes (a driver re-publishing the same status) are dropped.

    Raises:
        RecordingFormatError: unreadable log, no message on the channel, or an undecodable one.
    """
    import lcm
    from drake import lcmt_panda_status

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"LCM log {path} does not exist")
    msgs, channels = [], set()
    try:
        log = lcm.EventLog(str(path), "r")
    except Exception as exc:
        raise RecordingFormatError(f"{path}: not an LCM log ({exc})") from None
    for event in log:
        channels.add(event.channel)
        if event.channel != channel:
            continue
        try:
            msg = lcmt_panda_status.decode(event.data)
        except Exception as exc:
            raise RecordingFormatError(f"{path}: event {event.eventnum} on {channel!r} is not "
                                       f"an lcmt_panda_status ({exc})") from None
        if msgs and msg.utime <= msgs[-1].utime:
            continue
        msgs.append(msg)
    log.close()
    if not msgs:
        raise RecordingFormatError(f"{path}: no message on channel {channel!r} "
                                   f"(channels: {sorted(channels)})")
    return Recording(*_status_to_arrays(msgs), source=f"{path}:{channel}")


class PandaStatusRecorder:
    """Records ``lcmt_panda_status`` from a DrakeLcm channel into a :class:`Recording`.

    Subscribes on construction; messages arrive whenever the LCM is handled (the station's
    LcmInterfaceSystem, or ``lcm.HandleSubscriptions``). Not a LeafSystem: it is the recorder
    a bench script runs beside the robot, like ``lcm-logger``.
    """

    def __init__(self, lcm, channel: str = "PANDA_STATUS") -> None:
        from drake import lcmt_panda_status

        self._type = lcmt_panda_status
        self.channel = channel
        self.messages: list = []
        self.errors: list[str] = []
        lcm.Subscribe(channel, self._on_message)

    def _on_message(self, data: bytes) -> None:
        try:
            msg = self._type.decode(data)
        except Exception as exc:  # never raise into LCM's C callback
            self.errors.append(f"undecodable message on {self.channel!r}: {exc}")
            return
        if self.messages and msg.utime <= self.messages[-1].utime:
            return
        self.messages.append(msg)

    def to_recording(self) -> Recording:
        """The recorded samples; raises RecordingFormatError when fewer than 2."""
        if len(self.messages) < 2:
            raise RecordingFormatError(f"LCM channel {self.channel!r}: {len(self.messages)} "
                                       "status message(s) recorded, need at least 2")
        return Recording(*_status_to_arrays(self.messages), source=f"lcm:{self.channel}")
