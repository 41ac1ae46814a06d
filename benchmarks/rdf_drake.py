"""The Drake baseline of ``ura bench rdf`` (and ``ura bench ca``): a Panda plant whose only
proximity geometries are the RDF's repaired link meshes, queried with Drake's
``QueryObject.ComputeSignedDistanceToPoint`` (``Mesh`` where Drake's exact mesh distance accepts
the mesh, its ``Convex`` hull where it refuses it). Units: metres."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

__all__ = ["DrakeBaseline"]


def _drake_accepts_mesh(path: Path) -> bool:
    """Whether Drake's ComputeSignedDistanceToPoint works on this mesh file (as ``Mesh``)."""
    from pydrake.geometry import Mesh
    from pydrake.math import RigidTransform
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, CoulombFriction
    from pydrake.systems.framework import DiagramBuilder

    builder = DiagramBuilder()
    plant, sg = AddMultibodyPlantSceneGraph(builder, 0.0)
    body = plant.AddRigidBody("probe")
    plant.RegisterCollisionGeometry(body, RigidTransform(), Mesh(str(path)), "probe",
                                    CoulombFriction(0.5, 0.5))
    plant.Finalize()
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    qo = sg.get_query_output_port().Eval(sg.GetMyContextFromRoot(ctx))
    try:
        qo.ComputeSignedDistanceToPoint(np.array([0.3, 0.2, 0.1]))
    except RuntimeError:
        return False
    return True


class DrakeBaseline:
    """A Panda plant whose proximity geometries are the RDF's repaired link meshes."""

    def __init__(self, rdf) -> None:
        from pydrake.geometry import Convex, Mesh, Role
        from pydrake.math import RigidTransform
        from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, CoulombFriction
        from pydrake.systems.framework import DiagramBuilder

        from ura import models

        self._tmp = tempfile.TemporaryDirectory(prefix="ura_rdf_bench_")
        builder = DiagramBuilder()
        plant, sg = AddMultibodyPlantSceneGraph(builder, 0.0)
        (inst,) = models.add_model(plant, "panda").values()
        old = set(sg.model_inspector().GetAllGeometryIds(Role.kProximity))
        self.shapes: dict[str, str] = {}
        for name in rdf.link_names:
            i, x_lm = rdf.weights.links[name]
            path = Path(self._tmp.name) / f"mesh{i}.obj"
            if not path.exists():
                rdf.weights.meshes[i].mesh.export(path)
            # Drake's exact mesh point distance refuses some repaired meshes ("very sharp
            # edge"); those are measured as their convex hulls
            shape = Mesh(str(path)) if _drake_accepts_mesh(path) else Convex(str(path))
            self.shapes[name] = type(shape).__name__
            plant.RegisterCollisionGeometry(plant.GetBodyByName(name, inst),
                                            RigidTransform(x_lm), shape,
                                            f"rdf_{name}", CoulombFriction(0.5, 0.5))
        plant.Finalize()
        for gid in old:  # measure only the repaired meshes
            sg.RemoveRole(plant.get_source_id(), gid, Role.kProximity)
        self.diagram = builder.Build()
        self.plant, self.sg, self.inst = plant, sg, inst
        self.ctx = self.diagram.CreateDefaultContext()
        self.pctx = plant.GetMyMutableContextFromRoot(self.ctx)
        self.sgctx = sg.GetMyContextFromRoot(self.ctx)
        self.n_geometries = len(sg.model_inspector().GetAllGeometryIds(Role.kProximity))
        self.nv = plant.num_positions(inst)

    def query(self, q: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Distances (G, P) of every proximity geometry to the points, for q (7,)."""
        self.plant.SetPositions(self.pctx, self.inst,
                                np.concatenate([q, np.zeros(self.nv - len(q))]))
        qo = self.sg.get_query_output_port().Eval(self.sgctx)
        out = []
        for x in p:
            res = qo.ComputeSignedDistanceToPoint(x)
            out.append([r.distance for r in res])
        return np.array(out).T
