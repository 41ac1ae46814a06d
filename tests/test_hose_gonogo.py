"""Go/No-Go (thesis Sec. 1.3.3, Eq. 1.8-1.9): the decision, the pin-fit contact model, the
guard-banded pins, the controller on the cell and the hose_go_nogo application (small batch)."""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import VectorLogSink

from ura.diagrams.hose.common import add_hose_cell, wire_controller
from ura.diagrams.hose.gonogo import hose_batch
from ura.diagrams.run import run_scenario
from ura.diagrams.scenario import load_scenario
from ura.systems.hose.cell import CellLayout, GraspSpec
from ura.systems.hose.fit import HoseSpec, PinFit, lame_pressure, series_force
from ura.systems.hose.gonogo import (
    AMBIGUOUS,
    GO,
    NOGO,
    S_T,
    GaugeGeometry,
    GoNoGoController,
    GoNoGoParams,
    confusion,
    decide,
    insertion_force,
    min_detected_interference,
    verdict,
)
from ura.systems.hose.spiral import C_IT


def test_decision_is_eq_1_8_and_1_9():
    assert decide(0.041, 0.01e-3) == GO
    assert decide(0.030, 0.05e-3) == NOGO
    assert decide(0.041, 0.05e-3) == AMBIGUOUS  # depth reached but contact felt
    assert decide(0.030, 0.01e-3) == AMBIGUOUS  # stopped short without contact
    assert decide(math.nan, 0.0) == AMBIGUOUS
    assert verdict(GO, NOGO) == "accept"
    assert verdict(NOGO, NOGO) == "reject" and verdict(GO, GO) == "reject"
    assert verdict(GO, AMBIGUOUS) == "ambiguous"


def test_lame_pressure_thin_wall_limit_and_clearance():
    h = HoseSpec(1.6e-3, 1.62e-3, 10e6, 0.0)
    u = 1e-6
    t, r = 0.01e-3, 0.8e-3
    # thin wall: hoop strain u / r, p = E t u / r^2 (within the wall-thickness order t / r)
    assert lame_pressure(h, 1.6e-3 + 2 * u) == pytest.approx(10e6 * t * u / r**2, rel=0.03)
    assert lame_pressure(h, 1.55e-3) == 0.0
    assert PinFit(h, 1.5e-3).k_fit == 0.0
    p1, p2 = lame_pressure(HoseSpec(), 1.62e-3), lame_pressure(HoseSpec(), 1.64e-3)
    assert p2 == pytest.approx(2 * p1, rel=1e-9)  # linear in the interference
    fit = PinFit(HoseSpec(), 1.64e-3)
    assert fit.k_fit == pytest.approx(0.35 * p2 * math.pi * 1.64e-3, rel=1e-12)


def test_series_force():
    assert float(series_force(-1e-3, 100.0)) == 0.0
    assert float(series_force(1e-3, 100.0, 100.0)) == pytest.approx(0.05, rel=1e-12)
    assert float(series_force(1e-3, math.inf, 100.0)) == pytest.approx(0.1, rel=1e-12)
    assert float(series_force(1e-3, 0.0, 100.0)) == 0.0


def test_dead_band_is_where_the_static_indicator_reaches_the_margin():
    hose, g = HoseSpec(1.55e-3), GaugeGeometry()
    d = min_detected_interference(hose, g)
    F = float(insertion_force(hose, hose.inner_diameter + d, S_T, g))
    assert F / (2 * g.k_shear) == pytest.approx(1.5 * C_IT, rel=1e-6)
    assert 0 < d < 0.2e-3


def _tests(cases):
    lay, g = CellLayout(), GraspSpec()
    b = DiagramBuilder()
    logs = []
    q = GoNoGoParams()
    for k, (d, block) in enumerate(cases):
        start = np.asarray(lay.block(block).origin) - [g.column_length + 2e-3, 0, 0]
        cell = add_hose_cell(b, f"t{k}", lay, HoseSpec(d), g, seed=k, noise_std=0.003,
                             tcp0=start, start_held=True)
        ctrl = b.AddSystem(GoNoGoController(q, start))
        wire_controller(b, cell, ctrl)
        log = b.AddSystem(VectorLogSink(5, 0.02))
        b.Connect(ctrl.GetOutputPort("status"), log.get_input_port())
        flog = b.AddSystem(VectorLogSink(1, 0.02))
        b.Connect(cell.model.GetOutputPort("axial_force"), flog.get_input_port())
        logs.append((log, flog))
    sim = Simulator(b.Build())
    sim.AdvanceTo(2.6)
    ctx = sim.get_context()
    return [(lg.FindLog(ctx).data()[:, -1], fl.FindLog(ctx).data()[0]) for lg, fl in logs]


def test_controller_on_the_cell_go_and_no_go():
    # nominal on the Go pin (clearance) -> Go; undersized on the Go pin -> contact before s_t;
    # nominal on the No-Go pin (interference) -> No-Go
    (go, f_go), (under, f_under), (nogo, f_nogo) = _tests(
        [(1.60e-3, "go_d10"), (1.50e-3, "go_d10"), (1.60e-3, "nogo_d10")])
    assert int(go[0]) == GO and go[2] > S_T and go[4] < C_IT
    assert np.max(f_go) < 1e-9  # no interference, no axial force
    for st, f in ((under, f_under), (nogo, f_nogo)):
        assert int(st[0]) == NOGO
        assert 0.022 < st[2] < S_T  # past the pin's tip (22 mm), before s_t
        assert st[3] > C_IT
        assert np.max(f) > 1.0  # the indicator came from a real axial load [N]


def test_confusion_counts_and_rates():
    c = confusion(np.array([1, 1, 0, 0, 0], bool), np.array([1, 0, 0, 1, 0], bool))
    assert c["confusion"] == [[1, 1], [1, 2]]
    assert c["false_go_rate"] == pytest.approx(1 / 3, rel=1e-12)
    assert c["false_nogo_rate"] == pytest.approx(1 / 2, rel=1e-12)


def test_hose_go_nogo_app_quick():
    sc = load_scenario("hose_go_nogo")
    sc = dc.replace(sc, app=dc.replace(sc.app, fig_tests=2, batch=6))
    m = run_scenario(sc, progress=False)["metrics"]
    for key in ("false_go_rate", "false_nogo_rate", "confusion", "trials"):
        assert key in m
    assert m["false_go_undersized"] == 0 and m["false_go_rate"] == 0.0, m["per_hose"]
    # the blind share of the band is the dead band over the band's width
    band = 2 * sc.app.tolerance_mm
    assert m["unresolvable_band_fraction"] == pytest.approx(
        m["dead_band_interference_mm"] / band, rel=1e-9)
    assert 0.0 < m["unresolvable_band_fraction"] < 1.0
    assert m["trials"] == 6
    assert np.asarray(m["confusion"]).sum() == 6
    assert m["false_go_undersized"] == 0
    assert m["fig_1_22"]["go_tests_passed"] == 2 and m["fig_1_22"]["nogo_tests_passed"] == 2
    assert m["go_pin_mm"] > 1.55  # guard-banded above the lower limit


def test_confusion_batch_samples_the_whole_tolerance_band():
    """In-tolerance hoses uniform over [lower, upper] (their edges as often as the middle),
    out-of-tolerance ones uniform in out_band_mm beyond the limits: a 4000-hose batch's
    classes fill their bands (Kolmogorov-Smirnov distance to the uniform law below its 1 %
    critical value 1.63 / sqrt(n); the former N(1.6, 0.008 mm) class is at ~0.32)."""
    sc = load_scenario("hose_go_nogo")
    spec = dc.replace(sc.app, batch=4000)
    batch = hose_batch(spec)
    lo, hi = spec.nominal_id_mm - spec.tolerance_mm, spec.nominal_id_mm + spec.tolerance_mm
    bands = {"nominal": (lo, hi), "undersize": (lo - spec.out_band_mm, lo),
             "oversize": (hi, hi + spec.out_band_mm)}
    for cls, (a, b) in bands.items():
        d = np.sort([x * 1e3 for c, x in batch if c == cls])
        assert d.size > 1000
        assert a <= d[0] and d[-1] <= b
        u = (d - a) / (b - a)
        ks = np.max(np.abs(u - np.arange(1, d.size + 1) / d.size))
        assert ks < 1.63 / np.sqrt(d.size), (cls, ks)


@pytest.mark.parametrize("d_mm, expected", [(1.6, "go"), (1.5, "no_go")])
def test_go_test_on_the_hardware_station_with_emulated_devices(d_mm, expected):
    """The same GoNoGoController on the hardware tactile station (serial board + Modbus Hand-E
    on ptys, LCM wrist), the board's frames sheared by the emulated pin fit, in real time."""
    from ura.diagrams.hose.hardware import emulated_hose_bench, run_gonogo_hardware

    sc = load_scenario("hose_go_nogo")
    with emulated_hose_bench(sc, d_mm * 1e-3, "go") as bench:
        out = run_gonogo_hardware(sc, bench.devices(), before_start=bench.wrist.publish_status,
                                  on_step=bench.pump)
    assert out["fault"] is None
    assert out["decision"] == expected
    if expected == "go":
        assert out["s_stop_mm"] > 40.0 and out["C_I_max_mm"] < 0.04
    else:  # felt after the pin's tip (22 mm), before s_t
        assert 22.0 < out["s_stop_mm"] < 40.0 and out["C_I_at_stop_mm"] > 0.04


def test_hw_command_refuses_the_applications_that_need_the_ur5e_cell():
    import argparse

    from ura.diagrams.hose.hardware import hw_command
    from ura.diagrams.scenario import ScenarioError

    with pytest.raises(ScenarioError, match="Cartesian"):
        hw_command(argparse.Namespace(emulate_devices=True), load_scenario("hose_qc_cell"))
    with pytest.raises(ScenarioError, match="--tactile-port"):
        hw_command(argparse.Namespace(emulate_devices=False), load_scenario("hose_go_nogo"))
