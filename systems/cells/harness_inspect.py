"""Visual inspection of the routed harness (thesis Sec. 1.2.4, Fig. 1.13): per-clip crops of a
depth point cloud, a per-clip classifier interface, and the default geometric check.

Pipeline (Sec. 1.2.4, following [27]): "given the known clip poses, we crop a 10 x 10 cm region
around the target clip [...], align the cloud to a canonical orientation, and normalize
coordinates to [0, 1] before feeding them to the network." Here:

* :func:`crop_clip`: world points (N, 3) [m] -> the clip frame (x: the wires' passage, z: the
  clip's opening), kept inside :class:`CropBox` (10 x 10 cm in x-y, ``z_low``..``z_high`` in
  z), then normalised to [0, 1] per axis **by the box's fixed bounds** (not the cloud's own
  min / max), so a compartment sits at the same normalised place in every crop whatever the
  cloud holds. The orientation alignment is the clip frame itself.
* :class:`ClipClassifier`: the per-clip interface, ``probability(points_normalised) -> float``
  (probability that the wires are correctly inserted). The thesis's learned model (a shared
  PointNet++ encoder + a three-layer MLP head per clip) would plug in here; none ships.
* :class:`GeometricClipCheck`, the default classifier: every pass the clip should hold seated
  in the compartment box (:class:`ClipCompartment`, dimensions assumed) and none above the
  retention tab. A clip is given its expected passes as ``slots`` (lateral position y in the
  clip frame [m] from the route's parallel-insertion offset, bundle diameter [m]); a slot's
  coverage is the fraction of the compartment's length (``bins`` slices along x) that holds
  seat points within the bundle's radius + ``slot_tol`` of its y (density-independent: the
  camera's resolution does not matter). Probability = min over the slots of the coverage x
  n_in / (n_in + n_above), n_in / n_above the points in the compartment / in the entry above
  the tab: one sub-branch missed (an empty slot) or one resting on the tab fails the clip
  whatever the other pass did and in whichever order they came. No slots given: one bundle
  anywhere in the seat.
* :func:`register_clip_height` (URA's addition): the configured clip pose is what the robot
  believes; a clip mounted a few mm off its configured height would put the seat / tab
  boundaries of the crop in the wrong place (measured on the example's C2 lowered 4 mm: the
  wires resting on its tab read 1.0 in the configured crop). Before classifying, the crop's
  height is registered on the clip's own wall tops (the median height of the cloud over the
  side walls, within ``max_shift``); the lateral position is not registered.
* :func:`inspect_clips`: crop + classify every clip; a clip under ``threshold`` maps to the
  local corrective action of Sec. 1.2.5 ("errors trigger local corrective actions"): a push
  of that clip (:func:`corrective_operation`).

:func:`synthetic_cloud` renders what a top-down depth camera (the thesis's Zivid One) sees of
the bench, the clip bodies and the wires (their upper half-cylinders) with Gaussian depth noise,
for tests and the simulated cell. Pure numpy.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from .harness_config import Operation


@dataclass(frozen=True)
class CropBox:
    """The crop around a clip, in the clip frame [m]: ``size`` x ``size`` in x-y (centred),
    ``z_low``..``z_high`` in z (Sec. 1.2.4: 10 x 10 cm)."""

    size: float = 0.10
    z_low: float = -0.03
    z_high: float = 0.05

    @property
    def lower(self) -> np.ndarray:
        return np.array([-self.size / 2, -self.size / 2, self.z_low])

    @property
    def upper(self) -> np.ndarray:
        return np.array([self.size / 2, self.size / 2, self.z_high])

    def normalise(self, p_clip: np.ndarray) -> np.ndarray:
        """(M, 3) clip-frame points [m] -> [0, 1]^3 by the box's bounds."""
        return (p_clip - self.lower) / (self.upper - self.lower)

    def denormalise(self, u: np.ndarray) -> np.ndarray:
        return self.lower + np.asarray(u) * (self.upper - self.lower)


@dataclass(frozen=True)
class ClipCompartment:
    """Routing-clip geometry in the clip frame [m] (Fig. 1.6b; dimensions ASSUMED, the thesis
    gives none). The frame's origin is at the retention tab's lower edge on the passage's
    centre line (the route passes through it, the push goes ``PUSH_DEPTH`` = 5 mm below it);
    the compartment is the seat below the tab; the V-shaped entry is above it."""

    length: float = 0.016  # along x (the passage)
    width: float = 0.012  # along y, the seat between the deformable tabs
    seat_low: float = -0.010  # z of the compartment floor
    seat_high: float = -0.001  # z of the tab's underside
    tab_clearance: float = 0.001  # z above the origin beyond which a point is "above the tab"
    above_high: float = 0.020  # top of the region searched above the tab
    entry_width: float = 0.020  # V-entry's mouth at its top (along y)
    wall: float = 0.003  # side wall thickness

    def in_seat(self, p: np.ndarray) -> np.ndarray:
        """(M,) bool: clip-frame points inside the compartment box."""
        return ((np.abs(p[:, 0]) <= self.length / 2) & (np.abs(p[:, 1]) <= self.width / 2)
                & (p[:, 2] >= self.seat_low) & (p[:, 2] <= self.seat_high))

    def above_tab(self, p: np.ndarray) -> np.ndarray:
        """(M,) bool: points over the passage (entry mouth wide) higher than the tab."""
        return ((np.abs(p[:, 0]) <= self.length / 2)
                & (np.abs(p[:, 1]) <= self.entry_width / 2)
                & (p[:, 2] > self.tab_clearance) & (p[:, 2] <= self.above_high))


@runtime_checkable
class ClipClassifier(Protocol):
    """Per-clip classifier (Sec. 1.2.4): probability in [0, 1] that the wires are correctly
    inserted, from the clip's normalised crop (M, 3) in [0, 1]^3 (:func:`crop_clip`)."""

    def probability(self, points_normalised: np.ndarray) -> float: ...


@dataclass(frozen=True)
class GeometricClipCheck:
    """Default :class:`ClipClassifier`: wire points in the compartment, none above the tab
    (module docstring for the probability)."""

    compartment: ClipCompartment = ClipCompartment()
    crop: CropBox = CropBox()
    bins: int = 4  # slices of the compartment along x that must each hold wire points
    # expected passes: (lateral y in the clip frame [m], bundle diameter [m]); () -> one bundle
    # anywhere in the seat
    slots: tuple[tuple[float, float], ...] = ()
    slot_tol: float = 0.001  # [m] lateral placement tolerance of a bundle in its slot

    def slot_coverage(self, points_normalised: np.ndarray) -> list[float]:
        """Coverage in [0, 1] of each expected slot (one entry if no slots are given)."""
        p = self.crop.denormalise(np.asarray(points_normalised, float).reshape(-1, 3))
        seat = p[self.compartment.in_seat(p)]
        edges = np.linspace(-self.compartment.length / 2, self.compartment.length / 2,
                            self.bins + 1)
        out = []
        for y, d in self.slots or ((0.0, np.inf),):
            mine = np.abs(seat[:, 1] - y) <= d / 2 + self.slot_tol
            hist, _ = np.histogram(seat[mine, 0], bins=edges)
            out.append(float(np.count_nonzero(hist) / self.bins))
        return out

    def counts(self, points_normalised: np.ndarray) -> tuple[int, int, float]:
        """(n_in, n_above, coverage) of a normalised crop; coverage = the least covered
        slot's."""
        p = self.crop.denormalise(np.asarray(points_normalised, float).reshape(-1, 3))
        n_in = int(np.count_nonzero(self.compartment.in_seat(p)))
        n_above = int(np.count_nonzero(self.compartment.above_tab(p)))
        return n_in, n_above, min(self.slot_coverage(points_normalised))

    def probability(self, points_normalised: np.ndarray) -> float:
        n_in, n_above, coverage = self.counts(points_normalised)
        if n_in == 0:
            return 0.0
        return coverage * n_in / (n_in + n_above)


def to_clip_frame(points_world: np.ndarray, X_WC: np.ndarray) -> np.ndarray:
    """(N, 3) world points [m] -> the clip frame of pose X_WC (4, 4)."""
    R, o = X_WC[:3, :3], X_WC[:3, 3]
    return (np.asarray(points_world, float) - o) @ R


def crop_clip(points_world: np.ndarray, X_WC: np.ndarray, box: CropBox = CropBox(),
              ) -> np.ndarray:
    """The clip's crop, aligned to the clip frame and normalised to [0, 1]^3: (M, 3)."""
    p = to_clip_frame(points_world, X_WC)
    keep = np.all((p >= box.lower) & (p <= box.upper), axis=1)
    return box.normalise(p[keep])


@dataclass(frozen=True)
class ClipInspection:
    clip: str
    probability: float
    ok: bool
    points: int  # in the crop
    corrective: Operation | None  # the local corrective action when not ok


def corrective_operation(clip: str, side: str = "left") -> Operation:
    """The local corrective action of a failed clip (Sec. 1.2.5): push its wires again,
    vertically at the clip's side, beyond the retention tab."""
    return Operation("push", clip=clip, side=side)


def register_clip_height(points_world: np.ndarray, X_WC: np.ndarray,
                         compartment: ClipCompartment = ClipCompartment(),
                         max_shift: float = 0.006) -> np.ndarray:
    """(4, 4) X_WC moved along its z onto the clip's wall tops seen in the cloud: the median
    clip-frame z of the points over the middle of both side walls (|x| <= length / 2), if
    within ``max_shift`` [m] (else X_WC unchanged: no clip found there)."""
    c = compartment
    p = to_clip_frame(points_world, X_WC)
    y_mid = c.width / 2 + c.wall / 2
    sel = ((np.abs(p[:, 0]) <= c.length / 2) & (np.abs(np.abs(p[:, 1]) - y_mid) <= c.wall / 3)
           & (np.abs(p[:, 2]) <= max_shift))
    if np.count_nonzero(sel) < 10:
        return X_WC
    dz = float(np.median(p[sel, 2]))
    X = np.array(X_WC, float, copy=True)
    X[:3, 3] += dz * X[:3, 2]
    return X


def inspect_clips(points_world: np.ndarray, clip_frames: Mapping[str, np.ndarray],
                  classifiers: Mapping[str, ClipClassifier] | None = None,
                  threshold: float = 0.5, box: CropBox = CropBox(), register: bool = True,
                  compartment: ClipCompartment = ClipCompartment(),
                  ) -> dict[str, ClipInspection]:
    """Crop and classify every clip of ``clip_frames`` (name -> X_WC (4, 4), the configured
    poses); ``register``: the crop's height registered on the clip body first
    (:func:`register_clip_height`). Clips without a classifier of their own get
    :class:`GeometricClipCheck`."""
    default = GeometricClipCheck(crop=box)
    out = {}
    for name, X in clip_frames.items():
        if register:
            X = register_clip_height(points_world, X, compartment)
        crop = crop_clip(points_world, X, box)
        clf = (classifiers or {}).get(name, default)
        p = float(np.clip(clf.probability(crop), 0.0, 1.0))
        ok = p >= threshold
        out[name] = ClipInspection(name, p, ok, int(crop.shape[0]),
                                   None if ok else corrective_operation(name))
    return out


# ------------------------------------------------------------------ synthetic depth view
def _grid(lo: np.ndarray, hi: np.ndarray, spacing: float) -> np.ndarray:
    xs = np.arange(lo[0], hi[0] + 1e-12, spacing)
    ys = np.arange(lo[1], hi[1] + 1e-12, spacing)
    g = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)
    return g


def clip_body_points(X_WC: np.ndarray, compartment: ClipCompartment = ClipCompartment(),
                     spacing: float = 0.001) -> np.ndarray:
    """(K, 3) world points of a clip's visible top faces: its two side walls' tops, at the
    tab level z = 0 of the clip frame (so the clip's own body is never "above the tab")."""
    c, pts = compartment, []
    half = c.length / 2
    for sign in (-1.0, 1.0):
        y0 = sign * (c.width / 2)
        y1 = sign * (c.width / 2 + c.wall)
        g = _grid(np.array([-half, min(y0, y1)]), np.array([half, max(y0, y1)]), spacing)
        pts.append(np.column_stack([g, np.zeros(len(g))]))
    p = np.vstack(pts)
    return p @ X_WC[:3, :3].T + X_WC[:3, 3]


def wire_points(polyline: np.ndarray, diameter: float, spacing: float = 0.001,
                ) -> np.ndarray:
    """(K, 3) points of a wire's upper half-cylinder (what a camera above sees) along a world
    polyline (P, 3) [m] of its centre line."""
    poly = np.asarray(polyline, float)
    out = []
    r = diameter / 2
    angles = np.linspace(-np.pi / 2, np.pi / 2, max(3, int(np.pi * r / spacing) + 1))
    for a, b in zip(poly, poly[1:], strict=False):
        d = b - a
        L = np.linalg.norm(d)
        if L < 1e-9:
            continue
        t = d / L
        side = np.cross([0.0, 0.0, 1.0], t)
        side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-9 else np.array(
            [0.0, 1.0, 0.0])
        up = np.cross(t, side)
        s = np.arange(0.0, L, spacing)
        for ang in angles:
            off = r * (np.sin(ang) * side + np.cos(ang) * up)
            out.append(a + np.outer(s, t) + off)
    return np.vstack(out) if out else np.zeros((0, 3))


def synthetic_cloud(clip_frames: Mapping[str, np.ndarray], wires: Sequence[np.ndarray],
                    diameters: Sequence[float], bench_z: float, bench_xy: tuple[
                        tuple[float, float], tuple[float, float]],
                    noise_std: float = 0.2e-3, spacing: float = 0.001,
                    rng: np.random.Generator | None = None,
                    compartment: ClipCompartment = ClipCompartment()) -> np.ndarray:
    """(N, 3) world cloud [m]: the bench plane at ``bench_z`` over ``bench_xy`` = ((x0, x1),
    (y0, y1)) at 2 x ``spacing`` (coarser: it is not what the check reads), every clip's body,
    every wire's visible surface, plus depth (z) noise of ``noise_std``. Points of the bench
    hidden under a wire are not removed (the check does not look at the bench)."""
    rng = rng or np.random.default_rng(0)
    (x0, x1), (y0, y1) = bench_xy
    g = _grid(np.array([x0, y0]), np.array([x1, y1]), 2 * spacing)
    parts = [np.column_stack([g, np.full(len(g), bench_z)])]
    parts += [clip_body_points(X, compartment, spacing) for X in clip_frames.values()]
    parts += [wire_points(w, d, spacing) for w, d in zip(wires, diameters, strict=True)]
    cloud = np.vstack(parts)
    cloud[:, 2] += rng.normal(0.0, noise_std, len(cloud))
    return cloud


__all__ = ["ClipClassifier", "ClipCompartment", "ClipInspection", "CropBox",
           "GeometricClipCheck", "clip_body_points", "corrective_operation", "crop_clip",
           "inspect_clips", "register_clip_height", "synthetic_cloud", "to_clip_frame",
           "wire_points"]
