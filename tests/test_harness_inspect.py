"""Visual inspection of the harness clips (thesis Sec. 1.2.4): the crop is the clip's 10 x 10 cm
neighbourhood in the clip frame, normalised to [0, 1] by the box; the geometric check passes a
wire seated in the compartment and fails one left on the retention tab or beside the clip, and a
failed clip maps to a re-push (Sec. 1.2.5)."""

from __future__ import annotations

import numpy as np
import pytest

from ura.systems.cells.harness_inspect import (
    ClipClassifier,
    ClipCompartment,
    CropBox,
    GeometricClipCheck,
    crop_clip,
    inspect_clips,
    synthetic_cloud,
    to_clip_frame,
)


def _frame(xyz, yaw_deg: float) -> np.ndarray:
    a = np.radians(yaw_deg)
    X = np.eye(4)
    X[:3, :3] = [[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]]
    X[:3, 3] = xyz
    return X


CLIPS = {"A": _frame([0.50, 0.10, 0.03], 0.0), "B": _frame([0.70, -0.05, 0.03], -90.0)}
D = 0.0016  # wire diameter [m]


def _wire_through(X: np.ndarray, z_local: float, y_local: float = 0.0, half: float = 0.06,
                  ) -> np.ndarray:
    """A straight wire along the clip's x axis at clip-frame height z_local (centre line)."""
    pts = np.array([[-half, y_local, z_local], [half, y_local, z_local]])
    return pts @ X[:3, :3].T + X[:3, 3]


def _cloud(wires, seed: int = 0) -> np.ndarray:
    return synthetic_cloud(CLIPS, wires, [D] * len(wires), bench_z=0.0,
                           bench_xy=((0.35, 0.85), (-0.2, 0.25)), noise_std=0.2e-3,
                           rng=np.random.default_rng(seed))


def test_crop_is_aligned_and_normalised_by_the_box() -> None:
    box = CropBox()
    X = CLIPS["B"]
    # a point 3 cm along the clip's own x axis, 1 cm above it: same normalised place for any yaw
    p = (X[:3, :3] @ np.array([0.03, 0.0, 0.01]) + X[:3, 3])[None]
    far = (X[:3, :3] @ np.array([0.08, 0.0, 0.0]) + X[:3, 3])[None]  # outside the 10 cm square
    u = crop_clip(np.vstack([p, far]), X, box)
    assert u.shape == (1, 3)
    np.testing.assert_allclose(u[0], [0.8, 0.5, 0.5], atol=1e-12)  # exact affine map
    np.testing.assert_allclose(to_clip_frame(p, X)[0], [0.03, 0.0, 0.01], atol=1e-12)
    cloud = _cloud([_wire_through(X, -0.005)])
    crop = crop_clip(cloud, X, box)
    assert crop.min() >= 0.0 and crop.max() <= 1.0 and len(crop) > 100


def test_seated_wire_passes_and_wire_on_the_tab_fails() -> None:
    seated = [_wire_through(CLIPS["A"], -0.005), _wire_through(CLIPS["B"], -0.005)]
    res = inspect_clips(_cloud(seated), CLIPS)
    for name in CLIPS:
        assert res[name].ok and res[name].probability > 0.9, res[name]
        assert res[name].corrective is None
    # B's wire rests on the tab (centre d/2 above the tab's top): B fails, A still passes
    on_tab = [seated[0], _wire_through(CLIPS["B"], D / 2 + 0.001)]
    res = inspect_clips(_cloud(on_tab, seed=1), CLIPS)
    assert res["A"].ok
    assert not res["B"].ok and res["B"].probability < 0.1
    assert res["B"].corrective is not None and res["B"].corrective.op == "push"
    assert res["B"].corrective.clip == "B"


def test_wire_beside_the_clip_or_missing_fails() -> None:
    beside = [_wire_through(CLIPS["A"], -0.005, y_local=0.02)]  # missed the entry by 2 cm
    res = inspect_clips(_cloud(beside), {"A": CLIPS["A"]})
    assert not res["A"].ok and res["A"].probability < 1e-9  # nothing in the seat at all
    res = inspect_clips(_cloud([]), {"A": CLIPS["A"]})  # clip body and bench only
    assert not res["A"].ok


def test_partial_insertion_lowers_the_probability() -> None:
    """A wire that is seated over half the clip and rides up over the tab for the rest."""
    X = CLIPS["A"]
    half_in = np.array([[-0.06, 0, -0.005], [0.0, 0, -0.005], [0.002, 0, 0.004],
                        [0.06, 0, 0.004]]) @ X[:3, :3].T + X[:3, 3]
    check = GeometricClipCheck()
    p_half = check.probability(crop_clip(_cloud([half_in]), X))
    p_full = check.probability(crop_clip(_cloud([_wire_through(X, -0.005)]), X))
    assert p_half < 0.5 < p_full


def test_classifier_protocol_plugs_in() -> None:
    class Always:
        def __init__(self, p: float) -> None:
            self.p = p

        def probability(self, points_normalised: np.ndarray) -> float:
            assert points_normalised.ndim == 2 and points_normalised.shape[1] == 3
            return self.p

    assert isinstance(GeometricClipCheck(), ClipClassifier)
    cloud = _cloud([_wire_through(CLIPS["A"], -0.005)])
    res = inspect_clips(cloud, CLIPS, classifiers={"A": Always(0.2), "B": Always(0.9)})
    assert not res["A"].ok and res["B"].ok
    assert res["A"].probability == pytest.approx(0.2, abs=1e-12)  # passed through unchanged


def test_compartment_geometry_is_consistent() -> None:
    c = ClipCompartment()
    # the planner's push goes 5 mm below the clip frame: inside the seat
    assert c.seat_low < -0.005 < c.seat_high < 0.0 < c.tab_clearance
    assert c.entry_width > c.width


def _c4_split():
    """The example's clip C4 (world frame) and its two planned passes: (lateral y [m], bundle
    diameter [m]) of B11's wires 0-5 and 6-10 (offsets -3 / +3 mm)."""
    from pathlib import Path

    from ura.systems.cells.harness_config import load_harness_config
    from ura.systems.cells.harness_plan import plan_harness
    from ura.systems.cells.harness_world import passes_of

    cfg = load_harness_config(Path(__file__).resolve().parents[1] / "models" / "cells"
                              / "harness_example.yaml")
    X = cfg.bench.matrix() @ cfg.clips["C4"].matrix()
    slots = tuple((ps.lateral, ps.diameter) for ps in passes_of(cfg, plan_harness(cfg))
                  if ps.clip == "C4")
    return X, slots


def _bundle(X, slot, where: str) -> np.ndarray:
    y, d = slot
    c = ClipCompartment()
    z = {"seated": 0.5 * (c.seat_low + c.seat_high), "tab": d / 2 + 0.5 * c.tab_clearance,
         "missed": -X[2, 3] + d / 2}[where]
    if where == "missed":  # beside the clip, on the board
        y = np.copysign(c.width / 2 + c.wall + d / 2, y)
    return _wire_through(X, z, y_local=y)


def _c4_probability(cases, order=(0, 1), seed: int = 0) -> float:
    X, slots = _c4_split()
    wires = [_bundle(X, slots[k], cases[k]) for k in order]
    cloud = synthetic_cloud({"C4": X}, wires, [slots[k][1] for k in order], bench_z=0.0,
                            bench_xy=((0.4, 0.6), (-0.2, 0.0)), noise_std=0.2e-3,
                            rng=np.random.default_rng(seed))
    return GeometricClipCheck(slots=slots).probability(crop_clip(cloud, X))


def test_split_clip_expects_both_sub_branches() -> None:
    """C4 holds two sub-branches side by side (+-3 mm): it passes only with both seated; one
    missed fails it (its slot is empty), one left on the tab fails it in either pass order."""
    X, slots = _c4_split()
    assert len(slots) == 2
    ys = sorted(y for y, _ in slots)
    assert ys[0] == pytest.approx(-0.003, abs=1e-6) and ys[1] == pytest.approx(0.003, abs=1e-6)
    assert _c4_probability(("seated", "seated")) > 0.9
    for order in ((0, 1), (1, 0)):
        assert _c4_probability(("seated", "missed"), order) < 0.1
        assert _c4_probability(("missed", "seated"), order) < 0.1
        assert _c4_probability(("seated", "tab"), order) < 0.5
        assert _c4_probability(("tab", "seated"), order) < 0.5
    # without the expected passes, a seated sub-branch beside a missed one would pass
    cloud = synthetic_cloud({"C4": X}, [_bundle(X, slots[0], "seated"),
                                        _bundle(X, slots[1], "missed")],
                            [s[1] for s in slots], bench_z=0.0,
                            bench_xy=((0.4, 0.6), (-0.2, 0.0)),
                            rng=np.random.default_rng(0))
    assert GeometricClipCheck().probability(crop_clip(cloud, X)) > 0.5


def test_crop_height_is_registered_on_the_clip_walls() -> None:
    """A clip mounted 4 mm below its configured frame, its wires resting on its tab: the crop
    at the configured pose reads them as seated; registered on the clip's wall tops, it fails
    them; the seated case passes either way, and a clip 4 mm high with seated wires passes."""
    from ura.systems.cells.harness_inspect import register_clip_height

    c = ClipCompartment()
    believed = {"A": CLIPS["A"]}
    for dz, where, ok in ((-0.004, "tab", False), (-0.004, "seated", True),
                          (0.004, "seated", True)):
        actual = CLIPS["A"].copy()
        actual[2, 3] += dz
        z = D / 2 + 0.5 * c.tab_clearance if where == "tab" else -0.005
        cloud = synthetic_cloud({"A": actual}, [_wire_through(actual, z)], [D], bench_z=0.0,
                                bench_xy=((0.35, 0.85), (-0.2, 0.25)),
                                rng=np.random.default_rng(3))
        X = register_clip_height(cloud, CLIPS["A"], c)
        assert X[2, 3] == pytest.approx(actual[2, 3], abs=3e-4)  # noise 0.2 mm, median
        assert inspect_clips(cloud, believed)["A"].ok == ok, (dz, where)
        if where == "tab":  # what the unregistered crop made of it
            assert inspect_clips(cloud, believed, register=False)["A"].ok
