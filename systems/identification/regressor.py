"""The linear-in-parameters dynamic regressor of a MultibodyPlant, built numerically from Drake.

Rigid-body inverse dynamics (thesis Eq. 3.16, tau = M(q) qdd + C(q, qd) qd + G(q)) is linear in
each body's ten standard inertial parameters (Atkeson, An and Hollerbach 1986)::

    pi_b = [m, h_x, h_y, h_z, I_xx, I_yy, I_zz, I_xy, I_xz, I_yz]

with h = m c the first moment [kg m] (c the centre of mass in the body frame B) and I the
rotational inertia [kg m^2] about the body origin Bo, expressed in B. So::

    tau(q, qd, qdd) = Y(q, qd, qdd) pi + tau_fixed(q, qd, qdd)

where pi stacks the parameters of the identified bodies and tau_fixed is the contribution of
the bodies kept at their model values (e.g. the fingers).

Gravity is part of it: Drake's ``CalcInverseDynamics`` omits force elements, so the model's
inverse dynamics is ``CalcInverseDynamics - CalcGravityGeneralizedForces`` (both linear in pi).
Joint damping of the model file (0.003 N m s/rad on the Panda's arm joints) is not.

**How Y is built** (:meth:`InverseDynamicsModel.regressor`): numerically, from Drake's
``MultibodyPlant.CalcInverseDynamics`` on unit parameter perturbations. With the plant
Context's body parameters at the nominal pi0, column k is
``ID(pi0 + e_k) - ID(pi0)`` (exact, not a finite-difference approximation, because ID is
linear in pi; the perturbed spatial inertias need not be physically valid, so they are built
with ``skip_validity_check``). Then ``tau_fixed = ID(pi0) - Y pi0``.

**Base parameters** (:func:`base_parameters`): Y is rank deficient (parameters that never act,
or act only in combination). A QR decomposition with column pivoting of Y stacked over random
states (Gautier 1991) selects r independent columns P1; the base parameters are
``beta = pi[P1] + K pi[P2]`` with ``K = R11^-1 R12``, and ``tau = Y[:, P1] beta + tau_fixed``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: the Panda's bodies whose inertial parameters are identified (the hand is welded to link 7;
#: the two 15 g fingers are kept at their model values)
PANDA_ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
PANDA_BODIES = tuple(f"panda_link{i}" for i in range(1, 8)) + ("panda_hand",)
PARAMS_PER_BODY = 10
PARAM_NAMES = ("m", "hx", "hy", "hz", "Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz")


def spatial_inertia_to_pi(M) -> np.ndarray:
    """The 10 standard parameters (module docstring) of a Drake SpatialInertia about Bo."""
    m = M.get_mass()
    h = m * np.asarray(M.get_com())
    Im = M.CalcRotationalInertia().CopyToFullMatrix3()
    return np.array([m, *h, Im[0, 0], Im[1, 1], Im[2, 2], Im[0, 1], Im[0, 2], Im[1, 2]])


def pi_to_spatial_inertia(pi: np.ndarray):
    """A Drake SpatialInertia (about Bo, in B) from 10 standard parameters (mass != 0)."""
    from pydrake.multibody.tree import SpatialInertia, UnitInertia

    m = float(pi[0])
    if m == 0.0:
        raise ValueError("a body's mass parameter must be nonzero")
    G = UnitInertia(pi[4] / m, pi[5] / m, pi[6] / m, pi[7] / m, pi[8] / m, pi[9] / m)
    return SpatialInertia(m, np.asarray(pi[1:4]) / m, G, True)


def add_point_mass(pi: np.ndarray, mass: float, p_BoP_B: np.ndarray) -> np.ndarray:
    """pi of a body after attaching a point mass [kg] at p_BoP_B [m] (a payload)."""
    p = np.asarray(p_BoP_B, dtype=float)
    Ip = mass * (p @ p * np.eye(3) - np.outer(p, p))
    out = np.array(pi, dtype=float)
    out[0] += mass
    out[1:4] += mass * p
    out[4:] += [Ip[0, 0], Ip[1, 1], Ip[2, 2], Ip[0, 1], Ip[0, 2], Ip[1, 2]]
    return out


class InverseDynamicsModel:
    """Inverse dynamics and regressor of ``joint_names`` of a finalized plant.

    The other joints (e.g. the Panda's fingers) stay at the plant's default positions, at
    rest. Arrays: q, qd, qdd (N, n) [rad, rad/s, rad/s^2]; torques (N, n) [N m].
    """

    def __init__(self, plant, joint_names: Sequence[str] = PANDA_ARM_JOINTS,
                 body_names: Sequence[str] = PANDA_BODIES) -> None:
        from pydrake.multibody.tree import MultibodyForces

        self.plant = plant
        self.joint_names = tuple(joint_names)
        self.body_names = tuple(body_names)
        self._context = plant.CreateDefaultContext()
        joints = [plant.GetJointByName(j) for j in self.joint_names]
        self._q_index = np.array([j.position_start() for j in joints])
        self._v_index = np.array([j.velocity_start() for j in joints])
        self._bodies = [plant.GetBodyByName(b) for b in self.body_names]
        self._forces = MultibodyForces(plant)
        self._q_default = plant.GetPositions(self._context).copy()
        self.pi0 = np.concatenate([
            spatial_inertia_to_pi(b.CalcSpatialInertiaInBodyFrame(self._context))
            for b in self._bodies])

    @property
    def num_joints(self) -> int:
        """n."""
        return len(self.joint_names)

    @property
    def num_parameters(self) -> int:
        """P = 10 x number of bodies."""
        return self.pi0.size

    def parameter_labels(self) -> list[str]:
        """"body.param" for each entry of pi."""
        return [f"{b}.{p}" for b in self.body_names for p in PARAM_NAMES]

    def set_parameters(self, pi: np.ndarray) -> None:
        """Sets the bodies' inertial parameters in the model's own Context."""
        pi = np.asarray(pi, dtype=float).reshape(len(self._bodies), PARAMS_PER_BODY)
        for body, p in zip(self._bodies, pi, strict=True):
            body.SetSpatialInertiaInBodyFrame(self._context, pi_to_spatial_inertia(p))

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                         pi: np.ndarray | None = None) -> np.ndarray:
        """tau (N, n) [N m] from Drake's CalcInverseDynamics (plus gravity, module docstring)
        at parameters ``pi`` (default pi0)."""
        self.set_parameters(self.pi0 if pi is None else pi)
        return self._id_all(np.atleast_2d(q), np.atleast_2d(qd), np.atleast_2d(qdd))

    def _id_all(self, q, qd, qdd) -> np.ndarray:
        plant, ctx = self.plant, self._context
        nv = plant.num_velocities()
        full_q = self._q_default.copy()
        full_v = np.zeros(nv)
        full_a = np.zeros(nv)
        out = np.empty((q.shape[0], self.num_joints))
        for k in range(q.shape[0]):
            full_q[self._q_index] = q[k]
            full_v[self._v_index] = qd[k]
            full_a[self._v_index] = qdd[k]
            plant.SetPositions(ctx, full_q)
            plant.SetVelocities(ctx, full_v)
            # CalcInverseDynamics leaves out the force elements (gravity): tau_g is added as
            # the motor torque that holds the arm, -CalcGravityGeneralizedForces (Eq. 3.16's G)
            tau = (plant.CalcInverseDynamics(ctx, full_a, self._forces)
                   - plant.CalcGravityGeneralizedForces(ctx))
            out[k] = tau[self._v_index]
        return out

    def regressor(self, q: np.ndarray, qd: np.ndarray,
                  qdd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Y (N, n, P), tau_fixed (N, n)) with tau = Y pi + tau_fixed (module docstring)."""
        q, qd, qdd = np.atleast_2d(q), np.atleast_2d(qd), np.atleast_2d(qdd)
        tau0 = self.inverse_dynamics(q, qd, qdd, self.pi0)
        Y = np.empty((q.shape[0], self.num_joints, self.num_parameters))
        for k in range(self.num_parameters):
            pi = self.pi0.copy()
            pi[k] += 1.0
            Y[:, :, k] = self.inverse_dynamics(q, qd, qdd, pi) - tau0
        self.set_parameters(self.pi0)
        tau_fixed = tau0 - Y @ self.pi0
        return Y, tau_fixed

    def random_states(self, num: int, rng: np.random.Generator, lower: np.ndarray,
                      upper: np.ndarray, qd_max: float = 2.0,
                      qdd_max: float = 5.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``num`` random (q, qd, qdd) within the joint limits, for the base-parameter QR."""
        n = self.num_joints
        q = rng.uniform(lower, upper, (num, n))
        return q, rng.uniform(-qd_max, qd_max, (num, n)), rng.uniform(-qdd_max, qdd_max,
                                                                      (num, n))


@dataclass(frozen=True)
class BaseParameters:
    """The base-parameter reduction of a regressor (module docstring).

    Attributes:
        independent: (r,) indices P1 of pi kept as base columns.
        dependent: (P - r,) indices P2 regrouped into them.
        K: (r, P - r) with beta = pi[P1] + K pi[P2].
    """

    independent: np.ndarray
    dependent: np.ndarray
    K: np.ndarray

    @property
    def rank(self) -> int:
        """r, the number of base parameters."""
        return self.independent.size

    def beta(self, pi: np.ndarray) -> np.ndarray:
        """Base parameters (r,) of a standard-parameter vector pi (P,) (or (P, k))."""
        pi = np.asarray(pi, dtype=float)
        return pi[self.independent] + self.K @ pi[self.dependent]

    def reduce(self, Y: np.ndarray) -> np.ndarray:
        """The base regressor Y[..., P1]."""
        return Y[..., self.independent]


def base_parameters(Y: np.ndarray, rtol: float = 1e-8) -> BaseParameters:
    """QR with column pivoting of Y (rows x P, or (N, n, P)) -> :class:`BaseParameters`.

    ``rtol``: a pivot |R_kk| below ``rtol * |R_00|`` ends the independent set. Y should be
    stacked over enough random states that every combination acts (see
    :meth:`InverseDynamicsModel.random_states`).
    """
    from scipy.linalg import qr, solve_triangular

    W = Y.reshape(-1, Y.shape[-1])
    _, R, perm = qr(W, mode="economic", pivoting=True)
    diag = np.abs(np.diag(R))
    r = int(np.sum(diag > rtol * diag[0]))
    K = solve_triangular(R[:r, :r], R[:r, r:])
    return BaseParameters(np.asarray(perm[:r]), np.asarray(perm[r:]), K)
