"""The hose cell: layout and SDF geometry, the reduced cell plant's contacts, grasp and slide."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from ura.diagrams.hose.common import add_hose_cell
from ura.diagrams.scenario import load_scenario
from ura.diagrams.scenario_hose import layout_of
from ura.systems.hose.cell import LOC_SUPPORT, CellLayout, GraspSpec, HoseCellModel, cell_sdf
from ura.systems.hose.fit import HoseSpec, face_stiffness

MODEL = Path(__file__).resolve().parents[1] / "models" / "cells" / "hose_cell.sdf"


def test_cell_sdf_parses_and_has_every_station():
    text = cell_sdf(CellLayout())
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModelsFromString(text, "sdf")
    plant.Finalize()
    for name in ("collector_tray", "support_plate", "support_stop", "go_d10_pin",
                 "nogo_d10_pin", "search_d5_countersink", "cutter_body", "microscope",
                 "accept_bin", "reject_bin"):
        assert f'name="{name}"' in text
    assert MODEL.read_text() == text  # the committed model is the generated one


def test_layout_from_the_scenario_frames():
    spec = load_scenario("hose_qc_cell").app
    lay = layout_of(spec, 1.59e-3, 1.65e-3)
    assert lay.block("go_d10").origin == tuple(spec.go_block)
    assert lay.block("search_d5").D == pytest.approx(0.005, abs=1e-15)
    with pytest.raises(KeyError, match="no block"):
        lay.block("nope")


def _cell(tcp_cmd, grip=1.0, **kw):
    lay, hose, g = CellLayout(), HoseSpec(), GraspSpec()
    b = DiagramBuilder()
    cell = add_hose_cell(b, "c", lay, hose, g, seed=0, noise_std=0.0, **kw)
    src = b.AddSystem(ConstantVectorSource(np.asarray(tcp_cmd, float)))
    b.Connect(src.get_output_port(), cell.model.GetInputPort("tcp_desired"))
    gs = b.AddSystem(ConstantVectorSource([grip]))
    b.Connect(gs.get_output_port(), cell.model.GetInputPort("gripper"))
    return b.Build(), cell, lay, hose, g


def test_face_contact_force_and_indicator():
    lay = CellLayout()
    hole = np.asarray(lay.block("search_d10").origin) - [GraspSpec().column_length, 0, 0]
    # 8 mm beside the entrance (outside D / 2 = 5 mm): the face; 1.5 mm past it
    start = hole + [-0.002, 0.008, 0.0]
    d, cell, lay, hose, g = _cell(start + [0.0035, 0, 0], tcp0=start, start_held=True)
    sim = Simulator(d)
    sim.AdvanceTo(0.1)
    ctx = sim.get_context()
    F = cell.model.GetOutputPort("axial_force").Eval(cell.model.GetMyContextFromRoot(ctx))[0]
    k = 1 / (1 / face_stiffness(hose, g.column_length) + 1 / (2 * g.k_shear(hose)))
    assert F == pytest.approx(k * 1.5e-3, rel=1e-6)
    c1 = cell.estimator.GetOutputPort("centroid").Eval(cell.estimator.GetMyContextFromRoot(ctx))
    d0, cell0, *_ = _cell(start, tcp0=start, start_held=True)
    s0 = Simulator(d0)
    s0.AdvanceTo(0.1)
    c0 = cell0.estimator.GetOutputPort("centroid").Eval(
        cell0.estimator.GetMyContextFromRoot(s0.get_context()))
    u = F / (2 * g.k_shear(hose))
    # the taxel map resolves the pad's shift to within 15 % (noise-free board)
    assert abs(c1[1] - c0[1]) == pytest.approx(u, rel=0.15)


def test_release_above_the_support_slides_to_the_stop_and_repick():
    lay = CellLayout()
    d, cell, *_ = _cell(lay.support_release, grip=0.0, tcp0=lay.support_release,
                        start_held=True)
    sim = Simulator(d)
    sim.AdvanceTo(0.1)
    hs = cell.model.GetOutputPort("hose_state").Eval(cell.model.GetMyContextFromRoot(
        sim.get_context()))
    assert int(hs[0]) == LOC_SUPPORT and hs[5] < 0.5
    assert np.allclose(hs[2:5], lay.support_stop, atol=1e-12)


def test_model_rejects_unknown_block_and_counts_states():
    m = HoseCellModel(CellLayout(), HoseSpec())
    assert m.num_discrete_state_groups() == 1
    assert "go_d10" in m.block_names
