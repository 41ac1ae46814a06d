"""Wire-harness configuration and planning (thesis Sec. 1.2.3, 1.2.5): the example harness's
operations become TCP references that pass through every clip along its axis, bend the wires
no tighter than their minimum radius, and refuse what cannot be built, naming file and key."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from ura.systems.cells.harness_config import (
    HOLDER_TYPES,
    HarnessConfigError,
    load_harness_config,
    parse_harness_config,
)
from ura.systems.cells.harness_plan import (
    BEND_FACTOR,
    CLIP_AXIS_DEG,
    INDICATOR_STOP,
    PULL_SPEED,
    ROUTE_SPEED,
    TRACK_LENGTH,
    HarnessPlanError,
    grasp_point,
    plan_harness,
    taping_frame,
)
from ura.systems.trajectories.quaternion import quat_rotate

EXAMPLE = Path(__file__).resolve().parents[1] / "models" / "cells" / "harness_example.yaml"


@pytest.fixture(scope="module")
def example():
    return load_harness_config(EXAMPLE)


@pytest.fixture(scope="module")
def plans(example):
    return plan_harness(example)


def _doc() -> dict:
    return yaml.safe_load(EXAMPLE.read_text())


def _samples(plan, dt: float = 2e-3):
    t = np.arange(plan.t0, plan.tf, dt)
    return t, plan.trajectory.evaluate(t)


def test_example_plans_every_operation_in_order(plans, example) -> None:
    assert [p.op.op for p in plans] == [op.op for op in example.sequence]
    assert {p.arm for p in plans if p.op.op == "tape"} == {"auxiliary"}
    for a, b in zip(plans, plans[1:], strict=False):
        assert b.t0 == pytest.approx(a.tf, abs=1e-9)
    # every pull stops on the Sec. 1.2.5 threshold, each against the fins of its own holder
    doc = _doc()
    for p in (p for p in plans if p.op.op == "insert"):
        holder = doc["holders"][doc["branches"][p.op.branch]["connector"]]
        assert p.info["fin_force_N"] == pytest.approx(HOLDER_TYPES[holder["type"]][0],
                                                      abs=1e-12)
        assert p.info["indicator_stop_m"] == pytest.approx(INDICATOR_STOP, abs=1e-15)


def test_holder_fin_force_follows_its_type_in_the_file(monkeypatch) -> None:
    """The fin force of a pull comes from the holder's ``type`` in the configuration file:
    a stiffer (hypothetical) 6-pin holder type makes the plan's and the world's force rise."""
    from ura.systems.cells.harness_world import F_GUIDE, fin_force

    monkeypatch.setitem(HOLDER_TYPES, "pin6_stiff", (18.0, (6,), 0.012))
    doc = _doc()
    doc["holders"]["H6"]["type"] = "pin6_stiff"
    plans = plan_harness(parse_harness_config(doc, "cell.yaml"))
    fins = {p.op.branch: p.info["fin_force_N"] for p in plans if p.op.op == "insert"}
    assert fins["B6"] == pytest.approx(18.0, abs=1e-12)  # was 15 N with type pin6
    assert fins["B11"] == pytest.approx(11.0, abs=1e-12)  # the other holders unchanged
    s = np.linspace(0.0, TRACK_LENGTH, 3001)
    peak = max(fin_force(v, fins["B6"]) for v in s)
    assert peak == pytest.approx(F_GUIDE + 18.0, rel=0.01)  # the ramp's sampled top


def test_references_are_continuous_and_tool_points_down(plans, example) -> None:
    up = example.bench.rotation()[:, 2]
    for plan in plans:
        t, s = _samples(plan)
        step = np.linalg.norm(np.diff(s.p, axis=0), axis=1)
        v_max = np.linalg.norm(s.v, axis=1).max()
        # no jump between segments: every step within what the peak speed covers (+1 %)
        assert step.max() <= 1.01 * v_max * 2e-3 + 1e-9
        if plan.op.op != "tape":
            z_tool = quat_rotate(s.q, np.array([0.0, 0.0, 1.0]))
            assert np.allclose(z_tool, -up, atol=1e-9)


def test_route_passes_each_clip_along_its_axis(plans, example) -> None:
    bench = example.bench.matrix()
    up = example.bench.rotation()[:, 2]
    for plan in (p for p in plans if p.op.op == "route"):
        t, s = _samples(plan)
        v_h = s.v - np.outer(s.v @ up, up)
        along = np.linalg.norm(v_h, axis=1) > 0.5 * ROUTE_SPEED  # routing, not approaching
        for name in plan.info["clips"]:
            T = bench @ example.clips[name].matrix()
            d = np.where(along, np.linalg.norm(s.p - T[:3, 3], axis=1), np.inf)
            k = int(np.argmin(d))
            # through the clip (shifted sideways by the parallel-insertion offset)
            assert d[k] <= abs(plan.op.offset) + 2e-4
            v = s.v[k] / np.linalg.norm(s.v[k])
            angle = math.degrees(math.acos(min(1.0, abs(float(v @ T[:3, 0])))))
            assert angle <= CLIP_AXIS_DEG


def test_route_bends_no_tighter_than_the_wire_allows(plans, example) -> None:
    for plan in (p for p in plans if p.op.op == "route"):
        branch = example.branches[plan.op.branch]
        t, s = _samples(plan)
        speed = np.linalg.norm(s.v, axis=1)
        moving = speed > 0.5 * speed.max()  # the constant-speed route, not the approaches
        a_perp = np.linalg.norm(np.cross(s.v, s.a), axis=1)[moving] / speed[moving]
        curvature = a_perp / speed[moving] ** 2
        assert curvature.max() <= 1.0 / (BEND_FACTOR * branch.wire_diameter) + 1e-6
        if any(n in example.vias for n in plan.op.through):
            assert curvature.max() > 1.0  # and the vias do bend the route (radius < 1 m)


def test_insert_pulls_at_constant_speed_along_the_holder(plans, example) -> None:
    plan = plans[0]
    x_h = np.array(plan.info["pull_direction"])
    t = np.linspace(plan.info["pull_start_s"] + 0.1, plan.info["pull_end_s"] - 0.1, 50)
    v = plan.trajectory.evaluate(t).v
    assert np.allclose(v, PULL_SPEED * x_h, atol=1e-9)


def test_grasp_point_centres_the_wire_subset(example) -> None:
    b11 = example.branches["B11"]
    toward = np.array([1.0, -0.1, 0.03])  # any point ahead of the holder along +x
    p_all, w_all = grasp_point(example, b11, None, toward, "t")
    p_sub, w_sub = grasp_point(example, b11, (0, 5), toward, "t")
    # wires 0-5 of 11 are centred (2.5 - 5) pitches from the row's centre, sideways
    assert np.linalg.norm(p_sub - p_all) == pytest.approx(2.5 * b11.pitch, abs=1e-12)
    assert w_sub < w_all


def test_split_branch_grasp_is_the_subset_centre_not_offset(plans, example) -> None:
    """The parallel-insertion offset (+-3 mm) shifts the route only: the fingers close on the
    centre of the grasped subset (grasp_point), else wire 5 of B11 lies outside the opening."""
    from ura.systems.cells.harness_plan import MOVE_TIME

    split = [p for p in plans if p.op.op == "route" and p.op.wires is not None]
    assert len(split) == 2 and {p.op.offset for p in split} == {-0.003, 0.003}
    b11 = example.branches["B11"]
    for plan in split:
        first_clip = example.bench.matrix() @ example.clips[plan.op.through[0]].matrix()
        centre, opening = grasp_point(example, b11, plan.op.wires, first_clip[:3, 3], "t")
        # the TCP where the descent onto the wires ends (the route starts there)
        p_grasp = plan.trajectory.evaluate(np.array([plan.t0 + MOVE_TIME])).p[0]
        assert np.linalg.norm(p_grasp - centre) < 1e-9  # same point up to round-off
        np.testing.assert_allclose(plan.info["grasp_point"], centre, atol=1e-12)
        # every wire of the subset within the opening: |lateral - centre| + d/2 <= opening/2
        holder = example.bench.matrix() @ example.holders[b11.connector].frame.matrix()
        up = example.bench.rotation()[:, 2]
        d = first_clip[:3, 3] - holder[:3, 3]
        d -= (d @ up) * up
        side = np.cross(up, d / np.linalg.norm(d))
        row_centre = holder[:3, 3] + up * example.holders[b11.connector].exit_height
        first, last = plan.op.wires
        for w in range(first, last + 1):
            lateral = (w - 0.5 * (b11.pins - 1)) * b11.pitch
            off = abs((p_grasp - row_centre) @ side - lateral)
            assert off + b11.wire_diameter / 2 <= opening / 2 + 1e-12, (w, off)


def test_taping_frame_is_clip_offset_then_rotated(example) -> None:
    op = next(o for o in example.sequence if o.op == "tape")
    T = taping_frame(example, op)
    C = example.bench.matrix() @ example.clips[op.clip].matrix()
    a = math.radians(op.x_rot_deg)
    z_t = math.cos(a) * C[:3, 2] - math.sin(a) * C[:3, 1]  # RotX(a) of the clip's z
    assert np.allclose(T[:3, 0], C[:3, 0], atol=1e-12)
    assert np.allclose(T[:3, 2], z_t, atol=1e-12)
    # RotX then Trans: dx along the clip's x, dz along the TILTED z: the gun stays dz from the
    # wires' axis (the clip's x axis) and its z axis passes through it
    assert np.allclose(T[:3, 3], C[:3, 3] + op.dx * C[:3, 0] + op.dz * z_t, atol=1e-12)
    r = T[:3, 3] - C[:3, 3]
    r_perp = r - (r @ C[:3, 0]) * C[:3, 0]
    assert np.linalg.norm(r_perp) == pytest.approx(op.dz, abs=1e-12)
    assert np.linalg.norm(np.cross(r_perp, T[:3, 2])) < 1e-12  # aimed at the wires


@pytest.mark.parametrize(("edit", "message"), [
    (lambda d: d["sequence"][1]["through"].__setitem__(1, "C99"),
     "sequence[1].through[1]: 'C99' is not a clip or via"),
    (lambda d: d["branches"]["B6"].__setitem__("pins", 11),
     "branches.B6.pins: 11 pins do not fit holder H6"),
    (lambda d: d["sequence"].insert(0, {"op": "route", "branch": "B10", "through": ["C8"]}),
     "routed before its connector is inserted"),
    (lambda d: d["holders"]["H6"].__setitem__("type", "pin99"), "holders.H6.type"),
    (lambda d: d["sequence"][5].__setitem__("wires", [3, 20]), "sequence[5].wires"),
    (lambda d: d.pop("clips"), "clips: missing"),
])
def test_bad_configurations_name_file_and_key(edit, message) -> None:
    doc = _doc()
    edit(doc)
    with pytest.raises(HarnessConfigError, match=None) as info:
        parse_harness_config(doc, "cell.yaml")
    assert str(info.value).startswith("cell.yaml: ") and message in str(info.value)


@pytest.mark.parametrize(("edit", "message"), [
    (lambda d: d.__setitem__("holders", [1, 2]), "holders: expected a mapping of names"),
    (lambda d: d.__setitem__("branches", "x"), "branches: expected a mapping of names"),
    (lambda d: d.__setitem__("clips", 3), "clips: expected a mapping of names"),
    (lambda d: d.__setitem__("vias", ["V1"]), "vias: expected a mapping of names"),
    (lambda d: d.__setitem__("sequence", {"op": "insert"}), "sequence: expected a list"),
    (lambda d: d["clips"]["C1"].__setitem__("type", "pin6"), "clips.C1: unknown keys ['type']"),
    (lambda d: d["vias"]["V1"].__setitem__("rpy_deg", [0, 0, 90]),
     "vias.V1: unknown keys ['rpy_deg']"),
    (lambda d: d["bench"].__setitem__("type", "pin6"), "bench: unknown keys ['type']"),
])
def test_sections_of_the_wrong_type_and_stray_keys_are_config_errors(edit, message) -> None:
    """A section of the wrong type is a HarnessConfigError naming it (was AttributeError); a
    frame key that belongs elsewhere (a clip's ``type``, a via's ``rpy_deg``) is unknown."""
    doc = _doc()
    edit(doc)
    with pytest.raises(HarnessConfigError) as info:
        parse_harness_config(doc, "cell.yaml")
    assert str(info.value).startswith("cell.yaml: ") and message in str(info.value), info.value


@pytest.mark.parametrize(("edit", "message"), [
    # a clip at a corner (the route turns 90 deg inside it)
    (lambda d: d["sequence"][1].__setitem__("through", ["C1", "C2", "C3"]),
     "turns 43 deg at clip C2"),
    (lambda d: d["branches"]["B6"].__setitem__("length", 0.3), "needs"),
    (lambda d: d["branches"]["B11"].__setitem__("wire_diameter", 0.0022),
     "cannot separate wires 0-5 of B11"),
    (lambda d: d["clips"]["C2"].__setitem__("rpy_deg", [0, 0, 40]), "x axis is 40 deg off"),
])
def test_unbuildable_plans_are_refused_with_the_reason(edit, message) -> None:
    doc = copy.deepcopy(_doc())
    edit(doc)
    with pytest.raises(HarnessPlanError) as info:
        plan_harness(parse_harness_config(doc, "cell.yaml"))
    assert message in str(info.value) and "cell.yaml" in str(info.value)


def test_unreadable_file_is_one_clear_error(tmp_path) -> None:
    bad = tmp_path / "h.yaml"
    bad.write_text("bench: [unclosed")
    with pytest.raises(HarnessConfigError, match="not valid YAML"):
        load_harness_config(bad)
    with pytest.raises(HarnessConfigError, match="cannot read"):
        load_harness_config(tmp_path / "missing.yaml")


def test_taping_reference_comes_down_onto_the_gun_frame(example, plans) -> None:
    """The auxiliary arm's tool z points into the clip (down, tilted by x_rot) and the gun
    approaches from above the clip, never through the bench."""
    up = example.bench.rotation()[:, 2]
    for plan in (p for p in plans if p.op.op == "tape"):
        T = taping_frame(example, plan.op)
        t, s = _samples(plan)
        z_tool = quat_rotate(s.q, np.array([0.0, 0.0, 1.0]))
        cos_tilt = math.cos(math.radians(plan.op.x_rot_deg))
        assert np.allclose(z_tool @ up, -cos_tilt, atol=1e-9)
        assert np.all(s.p @ up >= T[:3, 3] @ up - 1e-9)  # never below the gun frame
        k = np.argmin(np.linalg.norm(s.p - T[:3, 3], axis=1))
        assert np.linalg.norm(s.p[k] - T[:3, 3]) < 1e-6  # reaches it
