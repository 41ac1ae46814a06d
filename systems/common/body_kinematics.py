"""Body poses and spatial velocities of a plant from a measured state, as a LeafSystem.

A simulated MultibodyPlant exports ``body_poses`` / ``body_spatial_velocities`` itself; a
hardware station has a plant only for visualisation, fed by the robots' measured joints.
:class:`BodyKinematicsFromState` gives that station the same two ports, computed from the
measured state, so an application (e.g. a simulated cable held by the real gripper, a digital
twin) reads them the same way on both backends.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import Context, LeafSystem

__all__ = ["BodyKinematicsFromState"]


class BodyKinematicsFromState(LeafSystem):
    """Input ``state`` (nq + nv,) of ``plant`` [q; v] (SI); outputs ``body_poses`` (a list of
    RigidTransform X_WB, one per body in BodyIndex order) and ``body_spatial_velocities`` (a list
    of SpatialVelocity V_WB), as MultibodyPlant's ports of the same names.

    The plant context used for the kinematics is scratch space (no state: it is fully
    overwritten from the input on every evaluation, so results never depend on history); it is
    one per system, so two contexts of this system must not be evaluated from two threads at
    once (Drake's Simulator evaluates one context at a time)."""

    def __init__(self, plant: MultibodyPlant) -> None:
        super().__init__()
        self._plant = plant
        self._scratch = plant.CreateDefaultContext()
        self._bodies = [plant.get_body(BodyIndex(i)) for i in range(plant.num_bodies())]
        n = plant.num_positions() + plant.num_velocities()
        self._state = self.DeclareVectorInputPort("state", n)
        deps = {self.input_port_ticket(self._state.get_index())}
        self.DeclareAbstractOutputPort(
            "body_poses", lambda: AbstractValue.Make([RigidTransform()] * len(self._bodies)),
            self._calc_poses, prerequisites_of_calc=deps)
        self.DeclareAbstractOutputPort(
            "body_spatial_velocities",
            lambda: AbstractValue.Make([SpatialVelocity()] * len(self._bodies)),
            self._calc_velocities, prerequisites_of_calc=deps)

    def _load(self, context: Context) -> Context:
        self._plant.SetPositionsAndVelocities(self._scratch,
                                              np.asarray(self._state.Eval(context)))
        return self._scratch

    def _calc_poses(self, context: Context, out: AbstractValue) -> None:
        c = self._load(context)
        out.set_value([self._plant.EvalBodyPoseInWorld(c, b) for b in self._bodies])

    def _calc_velocities(self, context: Context, out: AbstractValue) -> None:
        c = self._load(context)
        out.set_value([self._plant.EvalBodySpatialVelocityInWorld(c, b) for b in self._bodies])
