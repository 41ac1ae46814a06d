"""Spiral search (thesis Sec. 1.3.3, Eq. 1.6-1.7): the planner, the probe, the controller on the
cell, the hose_spiral_search application (few trials; the full 2 x 50 is the scenario)."""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import VectorLogSink

from ura.diagrams.hose.common import add_hose_cell, wire_controller
from ura.diagrams.run import run_scenario
from ura.diagrams.scenario import load_scenario
from ura.systems.hose.cell import CellLayout, GraspSpec
from ura.systems.hose.fit import HoseSpec
from ura.systems.hose.spiral import (
    C_IT,
    CONTACT,
    DONE,
    EXHAUSTED,
    FOUND,
    REACHED,
    P,
    ProbeParams,
    SpiralParams,
    SpiralSearchController,
    probe_reset,
    probe_step,
    spiral_points,
)


@pytest.mark.parametrize("D", [0.010, 0.005])
def test_spiral_points_follow_eq_1_6_with_uniform_spacing(D):
    pts = spiral_points(D, 3 * D)
    r = D / 2
    assert np.allclose(pts[0], 0.0, atol=1e-15)
    gaps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert gaps.max() < D  # the thesis' convergence condition
    # uniform spacing r (Eq. 1.7's first-order step: within a few % of r)
    assert np.all(np.abs(gaps / r - 1) < 0.05)
    # Eq. 1.6: rho = b theta, b = r / 2 pi; the first step from the centre is d theta =
    # r / b = 2 pi, so point 1 lies at theta = 2 pi (angle 0), the rest follow unwrapped
    rho = np.linalg.norm(pts, axis=1)
    theta = 2 * math.pi + np.unwrap(np.arctan2(pts[1:, 1], pts[1:, 0]))
    b = r / (2 * math.pi)
    assert np.allclose(rho[1:], b * theta, rtol=0, atol=1e-9)


def test_spiral_covers_the_disc_within_half_D():
    D, R = 0.005, 0.010
    pts = spiral_points(D, R + D / 2)
    g = np.linspace(-R, R, 41)
    X, Y = np.meshgrid(g, g)
    q = np.stack([X.ravel(), Y.ravel()], 1)
    q = q[np.linalg.norm(q, axis=1) <= R]
    nearest = np.min(np.linalg.norm(q[:, None] - pts[None], axis=2), axis=1)
    assert nearest.max() < D / 2  # every entrance of the disc is under a testing point


def test_spiral_rejects_bad_input():
    with pytest.raises(ValueError, match="D must be > 0"):
        spiral_points(0.0, 0.01)
    with pytest.raises(ValueError, match="spacing"):
        spiral_points(0.01, 0.01, spacing=0.02)


def _run_probe(c_of_s, s_target=0.02):
    q = ProbeParams()
    start, axis = np.zeros(3), np.array([1.0, 0, 0])
    p, tcp = probe_reset(), start.copy()
    for _ in range(500):
        s = tcp[0]
        p, cmd = probe_step(p, start, axis, tcp, np.array([0.0, c_of_s(s)]), q, s_target)
        tcp = cmd  # ideal tracking
        if int(p[P["phase"]]) == DONE:
            break
    return p


def test_probe_stops_on_the_indicator_and_on_the_depth():
    p = _run_probe(lambda s: 0.0 if s < 0.005 else 0.01 * (s - 0.005))  # 10 um per mm
    assert int(p[P["result"]]) == CONTACT
    assert 0.009 < p[P["s_stop"]] < 0.0105  # C_I = 0.04 mm at s = 9 mm, one step later
    assert p[P["ci"]] > C_IT
    p = _run_probe(lambda s: 1e-6)
    assert int(p[P["result"]]) == REACHED and p[P["s_stop"]] >= 0.02
    assert p[P["ci_max"]] < C_IT


def _one_search(err, D=0.010, radius=0.012):
    lay, hose, g = CellLayout(), HoseSpec(), GraspSpec()
    b = DiagramBuilder()
    hole = np.asarray(lay.block("search_d10").origin) - [g.column_length, 0, 0]
    params = SpiralParams(D, max_radius=radius)
    true = lay.shifted("search_d10", [0.0, *err])
    cell = add_hose_cell(b, "t", true, hose, g, seed=3, noise_std=0.003,
                         tcp0=hole - [params.standoff, 0, 0], start_held=True)
    ctrl = b.AddSystem(SpiralSearchController(params, hole))
    wire_controller(b, cell, ctrl)
    log = b.AddSystem(VectorLogSink(5, 0.02))
    b.Connect(ctrl.GetOutputPort("status"), log.get_input_port())
    flog = b.AddSystem(VectorLogSink(1, 0.02))
    b.Connect(cell.model.GetOutputPort("axial_force"), flog.get_input_port())
    sim = Simulator(b.Build())
    sim.AdvanceTo(8.0)
    ctx = sim.get_context()
    return log.FindLog(ctx).data(), flog.FindLog(ctx).data()[0], ctrl.points


def test_search_finds_an_offset_entrance_after_contacts():
    err = np.array([0.0, -0.0075])  # 7.5 mm: outside the first point's D / 2 = 5 mm
    st, force, pts = _one_search(err)
    final = st[:, -1]
    assert int(final[0]) == FOUND
    k = int(final[1])
    assert int(final[2]) == k + 1 >= 2
    assert np.linalg.norm(pts[k] - err) < 0.005  # the found point is over the entrance
    assert all(np.linalg.norm(pts[i] - err) >= 0.005 for i in range(k))  # the others were not
    # every rejected point was a real face contact: the tip met an axial force there
    assert force.max() > 1.0
    assert final[4] >= 0.020 - 1e-9  # the centring validation depth s_st


def test_search_exhausts_when_the_entrance_is_out_of_reach():
    st, _, pts = _one_search(np.array([0.0, 0.012]), radius=0.004)
    final = st[:, -1]
    assert int(final[0]) == EXHAUSTED
    assert int(final[2]) == len(pts)


def test_hose_spiral_search_app_quick():
    sc = load_scenario("hose_spiral_search")
    sc = dc.replace(sc, app=dc.replace(sc.app, trials=3), duration=8.0)
    m = run_scenario(sc, progress=False)["metrics"]
    for key in ("attempts_D10_median", "attempts_D10_max", "attempts_D5_median",
                "attempts_D5_max", "found_rate", "trials"):
        assert key in m
    assert m["trials"] == 6
    assert m["found_rate"] == pytest.approx(1.0, abs=1e-12)  # all 6 errors within reach
    # the spiral's covering bound for each sampled error radius |e|: its points grow in
    # radius, the found point lies within the countersink's capture D / 2 of the entrance,
    # so it is among the N(|e| + D/2) points inside that radius; the points inside
    # |e| - D/2 are all farther than D / 2 from it and were rejected on contact
    for t in m["per_trial"]:
        D = t["D_mm"] * 1e-3
        pts = spiral_points(D, sc.app.search_radius_mm * 1e-3)
        rho = np.linalg.norm(pts, axis=1)
        e = float(np.linalg.norm(t["error_mm"])) * 1e-3
        lower = int(np.sum(rho <= e - D / 2))
        upper = int(np.sum(rho < e + D / 2))
        assert t["outcome"] == "found", t
        assert lower < t["attempts"] <= upper, (t, lower, upper)
