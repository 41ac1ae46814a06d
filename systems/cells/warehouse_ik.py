"""Arm kinematics of the warehouse cell: the TCP of the 2FG7 adapter on a registry arm.

The TCP is the midpoint of the two fingertip pairs, ``tcp_offset`` [m] along the flange's
z axis (2FG7 body + adapter + the 126 deg fingers, Sec. 1.5.2: assumed 0.20 m). The tool
points down (flange z = -world z) with the fingertip pairs, 55 mm apart, along world x (the
cable's axis in the clips). :func:`solve_tcp_ik` gives joint configurations for TCP
positions (Drake's InverseKinematics, each solve seeded with the previous answer and pulled
towards it, so a chain of targets stays on one IK branch; every joint within +-pi);
:class:`TcpPosition` is the forward kinematics as a system (measured joints in, TCP
position out).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import MultibodyPlant
from pydrake.solvers import Solve
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from ura import models

TCP_OFFSET_M = 0.20
#: Flange orientation: z down, x along world x.
R_WT = RollPitchYaw(np.pi, 0.0, 0.0).ToRotationMatrix()


class IkError(RuntimeError):
    """No joint configuration reaches a TCP target."""


def arm_plant(robot_model: str) -> tuple[MultibodyPlant, models.RobotInfo]:
    """A finalized plant of the registry arm alone (welded at the world origin)."""
    plant = MultibodyPlant(0.0)
    models.add_model(plant, robot_model)
    plant.Finalize()
    return plant, models.robot_info(robot_model)


def tcp_position(plant: MultibodyPlant, info: models.RobotInfo, q: np.ndarray,
                 tcp_offset: float = TCP_OFFSET_M) -> np.ndarray:
    """(3,) TCP position in the world [m] at joint positions q (n,) [rad]."""
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, np.asarray(q, dtype=float))
    X_WF = plant.CalcRelativeTransform(context, plant.world_frame(),
                                       plant.GetFrameByName(info.ee_frame))
    return X_WF @ np.array([0.0, 0.0, tcp_offset])


def solve_tcp_ik(plant: MultibodyPlant, info: models.RobotInfo,
                 targets: Sequence[np.ndarray], q_seed: np.ndarray, *,
                 tcp_offset: float = TCP_OFFSET_M, tol: float = 1e-4,
                 angle_tol: float = 1e-3) -> list[np.ndarray]:
    """Joint configurations (n,) [rad] putting the TCP at each target (3,) [m] with the tool
    down. Raises IkError naming the target that cannot be reached."""
    flange = plant.GetFrameByName(info.ee_frame)
    q_first = np.asarray(q_seed, dtype=float)
    q_prev = q_first
    rng = np.random.default_rng(0)
    answers = []
    for i, p in enumerate(targets):
        p = np.asarray(p, dtype=float)
        # the previous answer first (one branch along the chain), then the start, then
        # seeded perturbations of it (a local solver can stall near a wrist singularity)
        seeds = [q_prev, q_first] + [q_prev + rng.normal(0.0, 0.3, q_prev.size)
                                     for _ in range(6)]
        for seed in seeds:
            q = _solve_one(plant, flange, p, seed, q_prev, tcp_offset, tol, angle_tol)
            if q is not None:
                break
        else:
            raise IkError(f"no {info.ee_frame} configuration puts the TCP at target {i} "
                          f"{np.round(p, 4).tolist()} m with the tool down")
        q_prev = q
        answers.append(q)
    return answers


def _solve_one(plant: MultibodyPlant, flange, p: np.ndarray, seed: np.ndarray,
               q_near: np.ndarray, tcp_offset: float, tol: float,
               angle_tol: float) -> np.ndarray | None:
    ik = InverseKinematics(plant, with_joint_limits=True)
    q = ik.q()
    ik.AddPositionConstraint(flange, [0.0, 0.0, tcp_offset], plant.world_frame(),
                             p - tol, p + tol)
    ik.AddOrientationConstraint(flange, RigidTransform().rotation(), plant.world_frame(),
                                R_WT, angle_tol)
    prog = ik.get_mutable_prog()
    # one turn either way at most (UR joints allow two; drivers and emulators often one)
    lower = np.maximum(plant.GetPositionLowerLimits(), -np.pi)
    upper = np.minimum(plant.GetPositionUpperLimits(), np.pi)
    prog.AddBoundingBoxConstraint(lower, upper, q)
    prog.AddQuadraticErrorCost(np.eye(q.size), q_near, q)
    prog.SetInitialGuess(q, seed)
    result = Solve(prog)
    return result.GetSolution(q) if result.is_success() else None


class TcpPosition(LeafSystem):
    """Forward kinematics: ``position_measured`` (n,) [rad] -> ``tcp_position`` (3,) [m].

    Stateless: the plant context it evaluates in is a scratch buffer whose positions are
    overwritten from the input at every evaluation (nothing is remembered between calls)."""

    def __init__(self, robot_model: str, tcp_offset: float = TCP_OFFSET_M) -> None:
        super().__init__()
        self._plant, self._info = arm_plant(robot_model)
        self._offset = tcp_offset
        self._scratch = self._plant.CreateDefaultContext()
        self._flange = self._plant.GetFrameByName(self._info.ee_frame)
        n = self._plant.num_positions()
        self._q = self.DeclareVectorInputPort("position_measured", n)
        self.DeclareVectorOutputPort("tcp_position", 3, self._calc, {self._q.ticket()})

    def _calc(self, context: Context, out: BasicVector) -> None:
        self._plant.SetPositions(self._scratch, self._q.Eval(context))
        X_WF = self._plant.CalcRelativeTransform(self._scratch, self._plant.world_frame(),
                                                 self._flange)
        out.SetFromVector(X_WF @ np.array([0.0, 0.0, self._offset]))


__all__ = ["R_WT", "TCP_OFFSET_M", "IkError", "TcpPosition", "arm_plant", "solve_tcp_ik",
           "tcp_position"]
