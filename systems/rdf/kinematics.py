"""Batched forward kinematics of a tree of revolute, prismatic and weld joints (numpy).

The tree is extracted from a Drake ``MultibodyPlant`` by :mod:`.robot` (and checked against
Drake's poses in the tests); evaluation here is pure numpy, vectorised over C
configurations: poses (C, B, 4, 4) for B bodies, joint axes in world (C, B, 3).

Body b's pose: X_WB = X_WP X_PF X_FM(q) X_MB (P the parent body, F/M the joint frames on
parent/child, X_MB = X_BM^-1). Revolute: X_FM = rotation by q about ``axis`` (in F = M
at q = 0); prismatic: translation q * axis; weld: the fixed X_FM.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .errors import RdfInputError

__all__ = ["PRISMATIC", "REVOLUTE", "WELD", "KinematicTree", "axis_angle_matrix",
           "kinematic_tree_from_plant"]

WELD, REVOLUTE, PRISMATIC = 0, 1, 2


def axis_angle_matrix(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rodrigues: rotations (C, 3, 3) by angles (C,) about a unit axis (3,)."""
    k = np.asarray(axis, float)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * kx + (1 - c) * (kx @ kx)


@dataclass
class KinematicTree:
    """Bodies in topological order (parents first).

    Attributes:
        bodies: body names.
        parent: (B,) parent body index, -1 for the world.
        joint_type: (B,) WELD / REVOLUTE / PRISMATIC of the joint to the parent.
        X_PF: (B, 4, 4) joint frame F in the parent body frame (world for parent -1).
        X_MB: (B, 4, 4) body frame in the joint's child frame M.
        X_FM0: (B, 4, 4) fixed X_FM of welds (identity otherwise).
        axis: (B, 3) unit joint axis in F (= M) for revolute/prismatic joints.
        q_index: (B,) index into the query vector q, or -1 for joints held at ``q_fixed``.
        q_fixed: (B,) position [rad or m] of joints not in q.
        nq: length of q.
    """

    bodies: list[str]
    parent: np.ndarray
    joint_type: np.ndarray
    X_PF: np.ndarray
    X_MB: np.ndarray
    X_FM0: np.ndarray
    axis: np.ndarray
    q_index: np.ndarray
    q_fixed: np.ndarray
    nq: int

    def __post_init__(self) -> None:
        n = len(self.bodies)
        for b in range(n):
            if self.parent[b] >= b:
                raise ValueError("bodies must be in topological order (parents first)")
        # moves[b, k]: q_k moves body b (its own joint or an ancestor's)
        moves = np.zeros((n, self.nq), dtype=bool)
        for b in range(n):
            if self.parent[b] >= 0:
                moves[b] = moves[self.parent[b]]
            if self.q_index[b] >= 0:
                moves[b, self.q_index[b]] = True
        self.moves = moves
        self.index = {name: i for i, name in enumerate(self.bodies)}
        self._prepare()

    def _prepare(self) -> None:
        """Constant parts of :meth:`forward`: Rodrigues matrices K, K^2 per joint axis and
        the world-frame parents' pose indices."""
        n = len(self.bodies)
        k = np.zeros((n, 3, 3))
        for b in range(n):
            a = self.axis[b]
            k[b] = [[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]]
        rev = self.joint_type == REVOLUTE
        self._K = np.where(rev[:, None, None], k, 0.0)
        self._K2 = self._K @ self._K
        self._pri = np.where((self.joint_type == PRISMATIC)[:, None], self.axis, 0.0)
        self._moving = self.joint_type != WELD
        self._qsel = np.where(self.q_index >= 0, self.q_index, 0)
        self._has_q = self.q_index >= 0
        # welds: X_PF X_FM0 X_MB is constant
        self._weld_local = self.X_PF @ self.X_FM0 @ self.X_MB
        self._parents = [int(p) for p in self.parent]

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Poses X_WB (C, B, 4, 4), joint axes in world (C, B, 3) and a point on each joint
        axis in world (C, B, 3) (the origin of frame F), for q (C, nq).

        The joint-local transforms X_PF X_FM(q) X_MB of all bodies are built in one batch
        (Rodrigues, R = I + sin(q) K + (1 - cos(q)) K^2); only the chain product
        X_WB = X_WP (X_PF X_FM X_MB) runs body by body. Axes/origins are zero for welds.
        """
        q = np.asarray(q, float)
        C, n = q.shape[0], len(self.bodies)
        th = np.where(self._has_q[None], q[:, self._qsel], self.q_fixed[None])  # (C, B)
        th = np.where(self._moving[None], th, 0.0)
        x_fm = np.empty((C, n, 4, 4))
        s, c = np.sin(th)[..., None, None], np.cos(th)[..., None, None]
        x_fm[..., :3, :3] = np.eye(3) + s * self._K + (1.0 - c) * self._K2
        x_fm[..., :3, 3] = th[..., None] * self._pri
        x_fm[..., 3, :] = (0.0, 0.0, 0.0, 1.0)
        local = self.X_PF @ x_fm @ self.X_MB  # (C, B, 4, 4)
        weld = ~self._moving
        if weld.any():
            local[:, weld] = self._weld_local[weld]
        X = np.empty((C, n + 1, 4, 4))  # last slot: the world (identity), parent -1
        X[:, n] = np.eye(4)
        if C == 1:  # 4x4 products: the chain is the only sequential part
            x1, l1 = X[0], local[0]
            for b, p in enumerate(self._parents):
                np.matmul(x1[p], l1[b], out=x1[b])
        else:
            for b, p in enumerate(self._parents):
                np.matmul(X[:, p], local[:, b], out=X[:, b])
        x_wp = X[:, self.parent]
        X = X[:, :n]
        x_wf = x_wp @ self.X_PF
        axis_w = np.einsum("cbij,bj->cbi", x_wf[..., :3, :3], self.axis)
        origin_w = x_wf[..., :3, 3].copy()
        axis_w[:, weld] = 0.0
        origin_w[:, weld] = 0.0
        return X, axis_w, origin_w

    def point_velocity_columns(self, body: int, p_W: np.ndarray, axis_w: np.ndarray,
                               origin_w: np.ndarray) -> np.ndarray:
        """d p / d q for material points of ``body`` currently at p_W (C, P, 3): (C, P, 3, nq)
        (revolute: axis x (p - o); prismatic: axis), from :meth:`forward`'s axes/origins."""
        C, P, _ = p_W.shape
        out = np.zeros((C, P, 3, self.nq))
        b = body
        while b >= 0:
            k = self.q_index[b]
            if k >= 0:
                a = axis_w[:, b][:, None, :]
                if self.joint_type[b] == REVOLUTE:
                    out[..., k] = np.cross(a, p_W - origin_w[:, b][:, None, :])
                else:
                    out[..., k] = np.broadcast_to(a, (C, P, 3))
            b = self.parent[b]
        return out


def kinematic_tree_from_plant(plant, instance, controlled: Sequence[str]) -> KinematicTree:
    """The numpy kinematic tree of one model instance of a finalized ``MultibodyPlant``.

    ``controlled`` names the joints that form q (in that order); all other single-dof joints
    are held at their default positions. Supports weld, revolute and prismatic joints.
    """
    joints = [plant.get_joint(j) for j in plant.GetJointIndices(instance)]
    by_child = {j.child_body().index(): j for j in joints}
    bodies = [plant.get_body(b) for b in plant.GetBodyIndices(instance)]
    world = plant.world_body().index()

    def depth(b) -> int:
        k, idx = 0, b.index()
        while idx in by_child and by_child[idx].parent_body().index() != world:
            idx = by_child[idx].parent_body().index()
            k += 1
        return k

    bodies.sort(key=lambda b: (depth(b), int(b.index())))
    pos = {b.index(): i for i, b in enumerate(bodies)}
    names = list(controlled)
    missing = [n for n in names if not any(j.name() == n for j in joints)]
    if missing:
        raise RdfInputError(f"controlled joints {missing} are not in the model instance")
    n = len(bodies)
    parent = np.full(n, -1)
    jtype = np.zeros(n, int)
    x_pf = np.tile(np.eye(4), (n, 1, 1))
    x_mb = np.tile(np.eye(4), (n, 1, 1))
    x_fm0 = np.tile(np.eye(4), (n, 1, 1))
    axis = np.zeros((n, 3))
    q_index = np.full(n, -1)
    q_fixed = np.zeros(n)
    for i, b in enumerate(bodies):
        j = by_child.get(b.index())
        if j is None:
            raise RdfInputError(f"body {b.name()!r} has no inboard joint in its instance")
        pb = j.parent_body().index()
        if pb != world:
            if pb not in pos:
                raise RdfInputError(f"joint {j.name()!r} attaches to another model instance")
            parent[i] = pos[pb]
        x_pf[i] = j.frame_on_parent().GetFixedPoseInBodyFrame().GetAsMatrix4()
        x_mb[i] = j.frame_on_child().GetFixedPoseInBodyFrame().inverse().GetAsMatrix4()
        kind = j.type_name()
        if kind == "weld":
            jtype[i] = WELD
            x_fm0[i] = j.X_FM().GetAsMatrix4()
        elif kind in ("revolute", "prismatic"):
            jtype[i] = REVOLUTE if kind == "revolute" else PRISMATIC
            ax = j.revolute_axis() if kind == "revolute" else j.translation_axis()
            axis[i] = np.asarray(ax, float) / np.linalg.norm(ax)
            if j.name() in names:
                q_index[i] = names.index(j.name())
            else:
                q_fixed[i] = float(j.default_positions()[0])
        else:
            raise RdfInputError(f"joint {j.name()!r} of type {kind!r} is not supported "
                                "(weld, revolute and prismatic are)")
    return KinematicTree([b.name() for b in bodies], parent, jtype, x_pf, x_mb, x_fm0, axis,
                         q_index, q_fixed, len(names))
