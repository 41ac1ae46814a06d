"""Point clouds over LCM in Drake's ``lcmt_point_cloud`` format (the hardware cloud port).

The message is the one Drake's C++ ``PointCloudToLcm`` publishes: ``width * height`` points of
``point_step`` bytes each, described by ``fields`` (name, byte offset, datatype, count); this
module reads and writes the x, y, z fields (FLOAT32 or FLOAT64) in Python, so a camera driver
publishing with Drake's C++ system, or a replay of a recorded sequence
(:func:`publish_cloud_sequence`), feeds the same port. Drake's Python bindings do not expose
the C++ message value, hence this codec.
"""

from __future__ import annotations

import time
from collections.abc import Iterable

import numpy as np
from drake import lcmt_point_cloud, lcmt_point_cloud_field

__all__ = ["decode_point_cloud", "encode_point_cloud", "publish_cloud_sequence"]

_DTYPES = {lcmt_point_cloud_field.FLOAT32: "<f4", lcmt_point_cloud_field.FLOAT64: "<f8"}


def encode_point_cloud(points_W: np.ndarray, utime: int = 0, frame_name: str = "world"
                       ) -> lcmt_point_cloud:
    """An unorganised (height 1) cloud of float32 x, y, z [m]."""
    p = np.asarray(points_W, dtype="<f4").reshape(-1, 3)
    msg = lcmt_point_cloud()
    msg.utime = int(utime)
    msg.frame_name = frame_name
    msg.width, msg.height = p.shape[0], 1
    fields = []
    for i, name in enumerate("xyz"):
        f = lcmt_point_cloud_field()
        f.name, f.byte_offset, f.datatype, f.count = name, 4 * i, lcmt_point_cloud_field.FLOAT32, 1
        fields.append(f)
    msg.fields = fields
    msg.num_fields = 3
    msg.flags = 0
    msg.point_step = 12
    msg.row_step = 12 * p.shape[0]
    msg.filler_size, msg.filler = 0, b""
    msg.data = p.tobytes()
    msg.data_size = len(msg.data)
    return msg


def decode_point_cloud(msg: lcmt_point_cloud) -> np.ndarray:
    """The (P, 3) float64 x, y, z [m] of a message (NaN rows kept: missing returns).

    Raises ValueError on a message without x/y/z fields, an unknown field type, or a data
    block whose size does not match width * height * point_step."""
    n = int(msg.width) * int(msg.height)
    step = int(msg.point_step)
    data = bytes(msg.data)
    if n == 0:
        return np.zeros((0, 3))
    if step <= 0 or len(data) < n * step:
        raise ValueError(f"lcmt_point_cloud: {len(data)} data bytes for {n} points of "
                         f"{step} bytes")
    by_name = {f.name: f for f in msg.fields}
    missing = [c for c in "xyz" if c not in by_name]
    if missing:
        raise ValueError(f"lcmt_point_cloud: no field(s) {missing}; fields: {sorted(by_name)}")
    raw = np.frombuffer(data[: n * step], dtype=np.uint8).reshape(n, step)
    out = np.empty((n, 3))
    for i, c in enumerate("xyz"):
        f = by_name[c]
        if f.datatype not in _DTYPES:
            raise ValueError(f"lcmt_point_cloud: field {c!r} has datatype {f.datatype}; "
                             "only FLOAT32 and FLOAT64 are read")
        dt = np.dtype(_DTYPES[f.datatype])
        col = raw[:, f.byte_offset:f.byte_offset + dt.itemsize]
        out[:, i] = np.ascontiguousarray(col).view(dt)[:, 0]
    return out


def publish_cloud_sequence(lcm: object, channel: str,
                           frames: Iterable[tuple[float, np.ndarray]],
                           realtime: bool = True) -> int:
    """Publish recorded clouds [(t [s], (P, 3) [m]), ...] on ``channel`` of a DrakeLcm (at
    their time stamps when ``realtime``). Returns the number published."""
    start = time.monotonic()
    count = 0
    for t, points in frames:
        if realtime:
            delay = start + float(t) - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        lcm.Publish(channel, encode_point_cloud(points, int(round(float(t) * 1e6))).encode())
        count += 1
    return count
