"""``CableSystem``: the mass-spring-damper cable of :mod:`.model` as a Drake LeafSystem.

Continuous state (``DeclareContinuousState(3n, 3n, 1)``): q = the n masses' positions (n, 3)
row-major [m], v = their velocities (n, 3) [m/s], z = the energy dissipated so far [J] (by the
Eq. 3.1 damping, the contact damping and friction and the attachment dampers). Being a
second-order continuous system, every Drake integrator applies (semi-explicit Euler, RK2/3,
RK45, implicit Euler, Radau, ...).

Attachments: each :class:`Attachment` ties one mass to an anchor with a spring-damper
(:class:`~.model.CableParams` ``attachment_stiffness`` / ``attachment_c``); the anchor is
fixed in the world or is a point of a plant body. With body anchors the system has the inputs
``body_poses`` (the plant's ``body_poses``: list of RigidTransform) and
``body_spatial_velocities`` (the plant's ``body_spatial_velocities``), and its output
``spatial_forces`` (list of ExternallyAppliedSpatialForce, the plant's
``applied_spatial_force`` input) applies the reaction to those bodies (the gripper feels the
cable).

The cable's scalars are a numeric parameter of the context (:meth:`CableSystem.set_params`).

Outputs: ``points`` (3n) [m], ``velocities`` (3n) [m/s], ``energy`` (5) = [kinetic, elastic,
gravity (z = 0 datum), dissipated D, total] [J], ``spatial_forces``. D >= 0 is the integral of
the dissipated power (minus the non-conservative forces' power, :func:`~.model.forces_into`),
so E_mech = E_0 - D and total = E_mech + D (the sum, PLUS D) is constant without input and
with fixed anchors (tests/test_dlo_system.py: with contact, friction and attachment damping
under RK5, within 2e-5 M g L; measured 2.7e-7).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce, SpatialVelocity
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from .model import CableParams, energies, forces_into, params_arrays

__all__ = ["Attachment", "CableSystem"]


@dataclass(frozen=True)
class Attachment:
    """Cable mass ``node`` (0 or n - 1 for an end; negative counts from the end) held at the
    point ``p_BA`` [m] of plant body ``body_index`` (None: ``p_BA`` is a world point)."""

    node: int
    body_index: int | None = None
    p_BA: tuple[float, float, float] = field(default=(0.0, 0.0, 0.0))


class CableSystem(LeafSystem):
    """The cable (module docstring). ``x0`` (n, 3) initial positions [m] (default: straight
    along +x from the origin), velocities zero."""

    def __init__(self, params: CableParams, x0: np.ndarray | None = None,
                 attachments: list[Attachment] | tuple[Attachment, ...] = ()) -> None:
        super().__init__()
        self.params = params
        n = params.n
        self._pa = params_arrays(params)
        self._att = tuple(attachments)
        self._idx = np.array([a.node % n for a in self._att], np.int64)
        self._body = [a for a in self._att if a.body_index is not None]
        x0 = (np.c_[np.arange(n) * params.segment_length, np.zeros((n, 2))]
              if x0 is None else np.asarray(x0, float).reshape(n, 3))
        self._x0 = x0.copy()
        init = np.concatenate([x0.reshape(-1), np.zeros(3 * n), [0.0]])
        self.DeclareContinuousState(BasicVector(init), 3 * n, 3 * n, 1)
        # the cable's scalars (params_arrays) as a numeric parameter: set_params changes the
        # cable of one context (domain randomisation) without rebuilding the diagram
        self.DeclareNumericParameter(BasicVector(self._pa))
        if self._body:
            self._poses = self.DeclareAbstractInputPort(
                "body_poses", AbstractValue.Make([RigidTransform()]))
            self._vels = self.DeclareAbstractInputPort(
                "body_spatial_velocities", AbstractValue.Make([SpatialVelocity()]))
        self.DeclareVectorOutputPort("points", 3 * n, self._calc_points)
        self.DeclareVectorOutputPort("velocities", 3 * n, self._calc_velocities)
        self.DeclareVectorOutputPort("energy", 5, self._calc_energy)
        self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc_spatial_forces)

    # ------------------------------------------------------------------ helpers
    def _split(self, context: Context) -> tuple[np.ndarray, np.ndarray, float]:
        s = context.get_continuous_state_vector().CopyToVector()
        n = self.params.n
        return s[: 3 * n].reshape(n, 3), s[3 * n: 6 * n].reshape(n, 3), float(s[-1])

    def _anchors(self, context: Context) -> tuple[np.ndarray, np.ndarray]:
        """Anchor positions and velocities in the world, (k, 3) [m], [m/s]."""
        k = len(self._att)
        p, v = np.zeros((k, 3)), np.zeros((k, 3))
        poses = vels = None
        if self._body:
            poses = self._poses.Eval(context)
            vels = self._vels.Eval(context)
        for j, a in enumerate(self._att):
            if a.body_index is None:
                p[j] = a.p_BA
                continue
            X = poses[int(a.body_index)]
            V = vels[int(a.body_index)]
            r = X.rotation().multiply(np.asarray(a.p_BA, float))
            p[j] = X.translation() + r
            w = V.rotational()
            v[j] = V.translational() + (w[1] * r[2] - w[2] * r[1], w[2] * r[0] - w[0] * r[2],
                                        w[0] * r[1] - w[1] * r[0])
        return p, v

    def anchor_positions(self, context: Context) -> np.ndarray:
        """(k, 3) [m] anchor points in the world."""
        return self._anchors(context)[0]

    def _params(self, context: Context) -> np.ndarray:
        return np.array(context.get_numeric_parameter(0).get_value())

    def set_params(self, context: Context, params: CableParams) -> None:
        """Use ``params`` (same n) in ``context``."""
        if params.n != self.params.n:
            raise ValueError(f"CableSystem has n = {self.params.n} masses, got {params.n}")
        context.get_mutable_numeric_parameter(0).SetFromVector(params_arrays(params))

    def _forces(self, context: Context) -> tuple[np.ndarray, float, np.ndarray]:
        x, v, _ = self._split(context)
        ap, av = self._anchors(context)
        f = np.empty_like(x)
        fa = np.zeros_like(ap)
        p = forces_into(x, v, self._params(context), self._idx, ap, av, f, fa)
        return f, p, fa

    # ------------------------------------------------------------------ framework
    def DoCalcTimeDerivatives(self, context: Context, derivatives) -> None:  # noqa: N802
        x, v, _ = self._split(context)
        f, p, _ = self._forces(context)
        m = context.get_numeric_parameter(0).GetAtIndex(0)
        derivatives.get_mutable_vector().SetFromVector(
            np.concatenate([v.reshape(-1), (f / m).reshape(-1), [p]]))

    def _calc_points(self, context: Context, out: BasicVector) -> None:
        out.SetFromVector(self._split(context)[0].reshape(-1))

    def _calc_velocities(self, context: Context, out: BasicVector) -> None:
        out.SetFromVector(self._split(context)[1].reshape(-1))

    def _calc_energy(self, context: Context, out: BasicVector) -> None:
        x, v, diss = self._split(context)
        ap, _ = self._anchors(context)
        kin, el, grav = energies(x, v, self._params(context), self._idx, ap)
        out.SetFromVector([kin, el, grav, diss, kin + el + grav + diss])

    def _calc_spatial_forces(self, context: Context, out: AbstractValue) -> None:
        forces = []
        if self._body:
            _, _, fa = self._forces(context)
            for j, a in enumerate(self._att):
                if a.body_index is None:
                    continue
                F = ExternallyAppliedSpatialForce()
                F.body_index = BodyIndex(int(a.body_index))
                F.p_BoBq_B = np.asarray(a.p_BA, float)
                F.F_Bq_W = SpatialForce(np.zeros(3), fa[j])
                forces.append(F)
        out.set_value(forces)

    def set_positions(self, context: Context, x: np.ndarray,
                      v: np.ndarray | None = None) -> None:
        """Set the masses' positions (n, 3) [m] and velocities (default 0), dissipated 0."""
        n = self.params.n
        v = np.zeros((n, 3)) if v is None else np.asarray(v, float)
        context.SetContinuousState(np.concatenate(
            [np.asarray(x, float).reshape(-1), v.reshape(-1), [0.0]]))
