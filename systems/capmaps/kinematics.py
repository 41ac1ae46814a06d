"""Forward kinematics, POE body Jacobian and manipulability (thesis Eq. 3.89-3.92).

Both robot families are described by a DH table (:mod:`.spec`): the UR robots by standard
DH, the Panda by modified (Craig) DH plus its flange and TCP offsets. :func:`poe_model`
turns a table into the product-of-exponentials form: screw axes S_i (n, 6) = (omega_i,
-omega_i x p_i) of the joint axes at q = 0 and the home pose H (4, 4) of the tool, in the
model base frame, so that T(q) = prod_i exp([S_i] q_i) H (Eq. 3.89). The body Jacobian
(Eq. 3.90) maps qdot to the tool's twist (omega, v) expressed in the tool frame (v: velocity
of the tool origin), which is Drake's J_V of the tool frame expressed in the tool frame.
Yoshikawa's index m = sqrt(det(J_b J_b^T)) (Eq. 3.91).
"""

from __future__ import annotations

import functools

import numpy as np

from . import _kernels_kin as _k
from .spec import CapmapInputError, RobotKinematics, robot_kinematics

__all__ = ["body_jacobian", "dh_joint_frames", "fk", "manipulability", "poe_model",
           "rigid_inverse"]


def rigid_inverse(X: np.ndarray) -> np.ndarray:
    """(4, 4) inverse of a rigid transform X (4, 4): [R^T, -R^T p]."""
    out = np.eye(4)
    out[:3, :3] = X[:3, :3].T
    out[:3, 3] = -X[:3, :3].T @ X[:3, 3]
    return out


def _std_dh(theta, d, a, alpha):
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    A = np.zeros((*np.shape(theta), 4, 4))
    A[..., 0, 0], A[..., 0, 1], A[..., 0, 2], A[..., 0, 3] = ct, -st * ca, st * sa, a * ct
    A[..., 1, 0], A[..., 1, 1], A[..., 1, 2], A[..., 1, 3] = st, ct * ca, -ct * sa, a * st
    A[..., 2, 1], A[..., 2, 2], A[..., 2, 3], A[..., 3, 3] = sa, ca, d, 1.0
    return A


def _mod_dh(theta, d, a, alpha):
    """Craig: Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    A = np.zeros((*np.shape(theta), 4, 4))
    A[..., 0, 0], A[..., 0, 1], A[..., 0, 3] = ct, -st, a
    A[..., 1, 0], A[..., 1, 1], A[..., 1, 2], A[..., 1, 3] = st * ca, ct * ca, -sa, -sa * d
    A[..., 2, 0], A[..., 2, 1], A[..., 2, 2], A[..., 2, 3] = st * sa, ct * sa, ca, ca * d
    A[..., 3, 3] = 1.0
    return A


def _tables(kin: RobotKinematics) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(d, a, alpha) per joint: UR standard DH; Panda modified DH (a, alpha of row i-1)."""
    if kin.family == "ur":
        d1, a2, a3, d4, d5, d6 = kin.dh
        return (np.array([d1, 0, 0, d4, d5, d6]), np.array([0, a2, a3, 0, 0, 0]),
                np.array([np.pi / 2, 0, 0, np.pi / 2, -np.pi / 2, 0]))
    d1, d3, a4, a5, d5, a7, _df, _dt = kin.dh
    return (np.array([d1, 0, d3, 0, d5, 0, 0]), np.array([0, 0, 0, a4, a5, 0, a7]),
            np.array([0, -np.pi / 2, np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2, np.pi / 2]))


def dh_joint_frames(kin: RobotKinematics | str, q: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Joint-axis frames (..., n, 4, 4) (z = axis) and tool pose (..., 4, 4) in the model base.

    q (..., n) [rad]. Frames are those of the DH table, moved into the model base frame.
    """
    kin = robot_kinematics(kin) if isinstance(kin, str) else kin
    q = np.asarray(q, dtype=np.float64)
    if q.shape[-1] != kin.n:
        raise CapmapInputError(f"{kin.name} has {kin.n} joints, q has shape {q.shape}")
    arr = kin.arrays()
    d, a, alpha = _tables(kin)
    T = np.broadcast_to(arr["X_model_dh"], (*q.shape[:-1], 4, 4)).copy()
    frames = []
    for i in range(kin.n):
        if kin.family == "ur":
            frames.append(T)  # joint i turns about z of DH frame i-1
            T = T @ _std_dh(q[..., i], d[i], a[i], alpha[i])
        else:
            T = T @ _mod_dh(q[..., i], d[i], a[i], alpha[i])
            frames.append(T)  # joint i turns about z of modified-DH frame i
    if kin.family == "panda":
        flange = np.eye(4)
        flange[2, 3] = kin.dh[6]
        T = T @ flange
    return np.stack(frames, axis=-3), T @ arr["X_dh_tool"]


def fk(q: np.ndarray, robot: RobotKinematics | str) -> np.ndarray:
    """(..., 4, 4) tool pose in the model base frame at q (..., n) [rad] (DH chain)."""
    return dh_joint_frames(robot, q)[1]


@functools.lru_cache(maxsize=16)
def _poe(name: str) -> tuple[np.ndarray, np.ndarray]:
    kin = robot_kinematics(name)
    frames, home = dh_joint_frames(kin, np.zeros(kin.n))
    w = frames[:, :3, 2]
    p = frames[:, :3, 3]
    screws = np.concatenate([w, -np.cross(w, p)], axis=1)
    screws.setflags(write=False)
    home.setflags(write=False)
    return screws, home


def poe_model(robot: RobotKinematics | str) -> tuple[np.ndarray, np.ndarray]:
    """(screws (n, 6) (omega, v), home (4, 4)) of the POE form, model base frame (read-only)."""
    return _poe(robot if isinstance(robot, str) else robot.name)


def _qs(q: np.ndarray, n: int) -> np.ndarray:
    q = np.ascontiguousarray(np.asarray(q, dtype=np.float64))
    if q.shape[-1] != n:
        raise CapmapInputError(f"q must have shape (..., {n}), got {q.shape}")
    return q


def body_jacobian(q: np.ndarray, robot: RobotKinematics | str) -> tuple[np.ndarray, np.ndarray]:
    """Body Jacobian (..., 6, n) (rows omega, v in the tool frame) and tool pose (..., 4, 4)."""
    screws, home = poe_model(robot)
    q = _qs(q, screws.shape[0])
    J, T = _k.body_jacobians(q.reshape(-1, screws.shape[0]), np.ascontiguousarray(screws),
                             np.ascontiguousarray(home))
    return J.reshape(*q.shape[:-1], 6, -1), T.reshape(*q.shape[:-1], 4, 4)


def manipulability(q: np.ndarray, robot: RobotKinematics | str) -> np.ndarray:
    """(...,) Yoshikawa m = sqrt(det(J_b J_b^T)) (Eq. 3.91) at q (..., n) [rad].

    m is unitless only up to the Jacobian's mixed units (rad/s and m/s rows); it is the same
    for the body and the space Jacobian (det Ad = 1).
    """
    screws, home = poe_model(robot)
    q = _qs(q, screws.shape[0])
    m = _k.manipulability(q.reshape(-1, screws.shape[0]), np.ascontiguousarray(screws),
                          np.ascontiguousarray(home))
    return m.reshape(q.shape[:-1])
