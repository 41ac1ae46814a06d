"""Sigmoid joint friction of thesis Eq. 3.18, with a regularised static term, as a LeafSystem.

Per joint j (``qd`` the joint velocity [rad/s]), the friction torque the motor must supply
(positive along the motion for phi_1, phi_2 > 0) is::

    tau_f,j(qd) = phi_1 / (1 + exp(-phi_2 (qd + phi_3))) - phi_1 / (1 + exp(-phi_2 phi_3))
                  + f_s tanh(qd / v_s)                                              (Eq. 3.18)

The first line is Eq. 3.18 verbatim (zero at qd = 0 by construction, asymmetric for
phi_3 != 0). The second is the static (stiction) term that the thesis measures separately
("the minimum torque needed to overcome stiction in both directions", Sec. 3.2.4) and MuJoCo
applies as ``frictionloss``; a continuous-time Drake plant has no stiction constraint, so it is
regularised with tanh over ``v_s`` [rad/s] (default 0.01 rad/s). Units: phi_1 and f_s [N m],
phi_2 [s/rad], phi_3 [rad/s].

:class:`JointFriction` outputs ``-tau_f`` (it opposes the motion) for the plant's
``applied_generalized_force`` input; joints can be switched off per joint.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

#: Table 3.4 of the thesis: the Panda's friction parameters before ("old") and after ("new")
#: the trajectory-based identification; rows phi_1 [N m], phi_2 [s/rad], phi_3 [rad/s].
TABLE_3_4_OLD = np.array([
    [0.55, 0.87, 0.64, 1.28, 0.84, 0.30, 0.56],
    [5.12, 9.07, 10.14, 5.59, 8.35, 17.13, 10.34],
    [0.04, 0.03, -0.05, 0.04, 0.03, -0.02, 0.01],
])
TABLE_3_4_NEW = np.array([
    [3.40, 1.98, 2.51, 2.44, 2.60, 1.19, 1.55],
    [9.67, 28.67, 9.83, 18.78, 4.19, 5.75, 1.70],
    [0.01, 0.01, -0.01, 0.01, 0.01, -0.01, 0.01],
])


def _sigmoid(x: np.ndarray) -> np.ndarray:
    # numerically safe logistic function
    return 0.5 * (1.0 + np.tanh(0.5 * x))


def sigmoid_friction(qd, phi1, phi2, phi3) -> np.ndarray:
    """Eq. 3.18: the dynamic friction torque [N m] at joint velocities ``qd`` [rad/s].

    All arguments broadcast (e.g. ``qd`` of shape (N, n) against parameters of shape (n,)).
    """
    qd = np.asarray(qd, dtype=float)
    return phi1 * (_sigmoid(phi2 * (qd + phi3)) - _sigmoid(phi2 * phi3))


def sigmoid_friction_basis(qd, phi2, phi3) -> np.ndarray:
    """Eq. 3.18 divided by phi_1 (the friction is linear in phi_1): shape of ``qd``."""
    qd = np.asarray(qd, dtype=float)
    return _sigmoid(phi2 * (qd + phi3)) - _sigmoid(phi2 * phi3)


def static_friction(qd, f_s, v_s: float = 0.01) -> np.ndarray:
    """The regularised static term f_s tanh(qd / v_s) [N m] (module docstring)."""
    return np.asarray(f_s, dtype=float) * np.tanh(np.asarray(qd, dtype=float) / v_s)


@dataclass(frozen=True)
class FrictionParameters:
    """Friction parameters of n joints (SI; see the module docstring).

    Attributes:
        phi: (3, n) rows phi_1 [N m], phi_2 [s/rad], phi_3 [rad/s] of Eq. 3.18.
        f_s: (n,) static friction [N m] (0: none).
        v_s: [rad/s] regularisation velocity of the static term.
    """

    phi: np.ndarray
    f_s: np.ndarray = field(default=None)  # type: ignore[assignment]
    v_s: float = 0.01

    def __post_init__(self) -> None:
        phi = np.atleast_2d(np.asarray(self.phi, dtype=float))
        if phi.shape[0] != 3:
            raise ValueError(f"phi must have 3 rows (phi_1, phi_2, phi_3), got shape {phi.shape}")
        if not np.all(np.isfinite(phi)):
            raise ValueError("friction parameters must be finite")
        n = phi.shape[1]
        f_s = np.zeros(n) if self.f_s is None else np.broadcast_to(
            np.asarray(self.f_s, dtype=float), (n,)).copy()
        if not self.v_s > 0:
            raise ValueError(f"v_s must be > 0, got {self.v_s}")
        object.__setattr__(self, "phi", phi)
        object.__setattr__(self, "f_s", f_s)

    @property
    def num_joints(self) -> int:
        """n, the number of joints."""
        return self.phi.shape[1]

    def torque(self, qd) -> np.ndarray:
        """tau_f [N m] (Eq. 3.18 + static term) at velocities ``qd`` [rad/s], shape (..., n)."""
        qd = np.asarray(qd, dtype=float)
        return (sigmoid_friction(qd, *self.phi) + static_friction(qd, self.f_s, self.v_s))


class JointFriction(LeafSystem):
    """Joint friction of Eq. 3.18 (+ static term) as a generalized force on a plant.

    Input ports:
        state: the plant's state [q; v] (size num_positions + num_velocities).
    Output ports:
        generalized_force: [N m] size num_velocities, ``-tau_f(v)`` on the friction joints'
        velocity indices, 0 elsewhere; connect it to the plant's
        ``applied_generalized_force`` input (sum with other forces with an Adder).

    Parameters:
        plant: the finalized MultibodyPlant (only read for sizes and joint indices).
        joint_names: the n joints the parameters belong to (single-dof joints).
        params: their :class:`FrictionParameters`.
        enabled: n booleans, per-joint switch (default all on). A numeric parameter of the
            Context (``enabled`` vector, 0/1), so a Context can switch joints without a new
            system.

    No state; the parameters live in the Context as a numeric parameter.
    """

    def __init__(self, plant, joint_names: Sequence[str], params: FrictionParameters,
                 enabled: Sequence[bool] | None = None, model_instance=None) -> None:
        super().__init__()
        n = len(joint_names)
        if params.num_joints != n:
            raise ValueError(f"{params.num_joints} friction parameter columns for {n} joints")
        self._v_index = []
        for name in joint_names:
            joint = (plant.GetJointByName(name) if model_instance is None
                     else plant.GetJointByName(name, model_instance))
            if joint.num_velocities() != 1:
                raise ValueError(f"joint {name!r} has {joint.num_velocities()} velocities; "
                                 "friction applies to single-dof joints")
            self._v_index.append(joint.velocity_start())
        self._v_index = np.array(self._v_index, dtype=int)
        self._nq = plant.num_positions()
        self._nv = plant.num_velocities()
        self._v_s = params.v_s
        on = np.ones(n) if enabled is None else np.asarray(enabled, dtype=float).reshape(n)
        self._param_index = self.DeclareNumericParameter(
            BasicVector(np.concatenate([params.phi.reshape(-1), params.f_s, on])))
        self._n = n
        self._state = self.DeclareVectorInputPort("state", self._nq + self._nv)
        self.DeclareVectorOutputPort("generalized_force", self._nv, self._calc)

    def set_enabled(self, context: Context, enabled: Sequence[bool]) -> None:
        """Switches friction per joint in ``context`` (n booleans)."""
        values = context.get_mutable_numeric_parameter(self._param_index)
        vec = values.get_mutable_value()
        vec[4 * self._n:] = np.asarray(enabled, dtype=float).reshape(self._n)

    def get_parameters(self, context: Context) -> tuple[FrictionParameters, np.ndarray]:
        """(parameters, enabled mask) held in ``context``."""
        values = context.get_numeric_parameter(self._param_index).get_value()
        n = self._n
        phi = np.asarray(values[:3 * n]).reshape(3, n)
        return (FrictionParameters(phi, values[3 * n:4 * n], self._v_s),
                np.asarray(values[4 * n:]) > 0.5)

    def _calc(self, context: Context, output: BasicVector) -> None:
        params, on = self.get_parameters(context)
        x = self._state.Eval(context)
        qd = x[self._nq + self._v_index]
        tau = np.zeros(self._nv)
        tau[self._v_index] = -params.torque(qd) * on
        output.SetFromVector(tau)
