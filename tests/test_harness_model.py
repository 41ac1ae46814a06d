"""The wire-harness cell's bench model (thesis Sec. 1.2.2, Fig. 1.9): generated from the example
configuration, shipped as models/cells/harness_bench.sdf, with its holders and clips where the
configuration puts them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pydrake.geometry import Role
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.framework import DiagramBuilder

from ura import models
from ura.systems.cells.harness_config import load_harness_config
from ura.systems.cells.harness_inspect import ClipCompartment
from ura.systems.cells.harness_model import bench_sdf

CELLS = Path(__file__).resolve().parents[1] / "models" / "cells"


@pytest.fixture(scope="module")
def example():
    return load_harness_config(CELLS / "harness_example.yaml")


def test_shipped_sdf_is_the_generated_one(example) -> None:
    assert (CELLS / "harness_bench.sdf").read_text() == bench_sdf(example)


def test_bench_geometry_sits_at_the_configured_frames(example) -> None:
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.0), builder)
    parser = Parser(plant)
    models.configure_package_map(parser.package_map())
    (inst,) = parser.AddModels(str(CELLS / "harness_bench.sdf"))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("bench", inst))
    plant.Finalize()
    inspector = scene_graph.model_inspector()
    body = plant.GetBodyByName("bench", inst)
    ids = {inspector.GetName(g).split("::")[-1]: g for g in
           plant.GetVisualGeometriesForBody(body)}
    assert len(ids) == 1 + 3 * len(example.holders) + 3 * len(example.clips)
    c = ClipCompartment()
    for name, f in example.clips.items():
        for side in ("l", "r"):
            g = ids[f"clip_{name}_wall_{side}"]
            X = inspector.GetPoseInFrame(g)
            size = inspector.GetShape(g).size()
            top = X.translation()[2] + size[2] / 2
            assert top == pytest.approx(f.xyz[2], abs=1e-6)  # tab level = clip frame (1 um: %.6g)
            lateral = f.rotation().T @ (X.translation() - np.asarray(f.xyz))
            assert abs(lateral[1]) == pytest.approx(c.width / 2 + c.wall / 2, abs=1e-6)
    for name, h in example.holders.items():
        X = inspector.GetPoseInFrame(ids[f"holder_{name}"])
        assert np.allclose(X.translation()[:2], h.frame.xyz[:2], atol=1e-6)
    assert inspector.NumGeometriesWithRole(Role.kProximity) == 0  # visual only (module doc)


def test_cell_has_two_ur5s_that_reach_the_board() -> None:
    """The registry cell: ur5_manip and ur5_aux (a UR5 standing in for the M0609)."""
    from pydrake.multibody.plant import MultibodyPlant

    info = models.get_model("harness_cell")
    assert info.instances == {"ur5_manip": "ur5", "ur5_aux": "ur5"}
    plant = MultibodyPlant(0.0)
    added = models.add_model(plant, "harness_cell")
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    for name in ("ur5_manip", "ur5_aux"):
        base = plant.GetFrameByName("base_link", added[name])
        p = plant.CalcRelativeTransform(ctx, plant.world_frame(), base).translation()
        # base within a UR5's reach (0.85 m) of the board's centre (0.635, -0.16)
        assert np.linalg.norm(p[:2] - [0.635, -0.16]) < 0.6
