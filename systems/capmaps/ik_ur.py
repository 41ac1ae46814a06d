"""Closed-form inverse kinematics of the UR5 / UR5e / UR10, all 8 branches (Sec. 3.4.2).

Standard DH (Rz(theta) Tz(d) Tx(a) Rx(alpha)), alpha = (pi/2, 0, 0, pi/2, -pi/2, 0),
a = (0, a2, a3, 0, 0, 0), d = (d1, 0, 0, d4, d5, d6) (values in :mod:`.spec`). Targets and
results are in the registry model's frames: ``T`` is the pose of ``tool0`` in ``base_link``
(4x4, metres); internally T_dh = X_dh0_model T X_tool_dh6 (for the UR models
X_dh0_model = Rz(pi), X_tool_dh6 = I).

The solution (wrist centre p5 = p - d6 z6):

- theta1 = atan2(p5y, p5x) +- acos(d4 / |p5_xy|) + pi/2 (shoulder branch s)
- theta5 = +-acos((px s1 - py c1 - d4) / d6) (wrist branch w)
- theta6 = atan2((-r01 s1 + r11 c1) / s5, (r00 s1 - r10 c1) / s5)
- frame 4 from p4 = p - d6 z6 + d5 (s6 x6 + c6 y6) and x4 = c5 (c6 x6 - s6 y6) - s5 z6, seen
  from frame 1: the planar 2-link problem (X, Y) with c3 = (X^2 + Y^2 - a2^2 - a3^2) /
  (2 a2 a3) (Eq. 3.86), theta3 = +-acos(c3) (elbow branch e), theta2 = atan2(Y, X) -
  atan2(a3 s3, a2 + a3 c3), theta4 = theta234 - theta2 - theta3.

The kernels (:mod:`._kernels_ur`) solve every branch as (cos, sin) pairs with square roots
and complex products only, and take the angles with atan2 only where q is returned or a
joint's limits are narrower than [-pi, pi] (the reachability counts of the UR models need
no trigonometric call at all); :func:`ur_ik_numpy` is the plain trigonometric form.

Branch id ``4 s + 2 w + e`` (0..7). Angles are returned in (-pi, pi]:
one representative per branch; the UR's +-2 pi joints admit a 2 pi-shifted twin of each,
which is not counted separately (the thesis's "up to 8 solutions").

Feasibility mask (Eq. 3.85-3.86), a branch is admissible when all hold:

- geometric validity: |p5_xy| >= |d4|, |cos theta5| <= 1, |c3| <= 1;
- numerical stability: |sin theta5| >= EPS_WRIST (else theta6 is undetermined),
  |p5_xy| >= EPS_SHOULDER and |(X, Y)| >= EPS_SHOULDER, and the residual
  max |FK_dh(q) - T_dh| over the 12 entries of [R | p] <= EPS_RESIDUAL ([m] and unitless);
- joint limits q_lower <= q <= q_upper (the model's).
"""

from __future__ import annotations

import numpy as np

from . import _kernels_ur as _k
from .kinematics import rigid_inverse as _rigid_inv
from .spec import CapmapInputError, RobotKinematics, robot_kinematics

__all__ = [
    "EPS_RESIDUAL",
    "EPS_SHOULDER",
    "EPS_WRIST",
    "ur_fk",
    "ur_ik",
    "ur_ik_numpy",
    "ur_params",
]

EPS_WRIST = 1e-6  # |sin theta5| below this: wrist singularity, branch rejected
EPS_SHOULDER = 1e-9  # [m] wrist centre / frame-4 origin on a joint axis: rejected
EPS_RESIDUAL = 1e-9  # max entry error of FK(q) vs the target [m, unitless]


def _kin(robot: str | RobotKinematics) -> RobotKinematics:
    kin = robot_kinematics(robot) if isinstance(robot, str) else robot
    if kin.family != "ur":
        raise CapmapInputError(f"{kin.name} is not a UR robot (ik_ur covers ur5, ur5e, ur10)")
    return kin


def ur_params(robot: str | RobotKinematics, *, eps_wrist: float = EPS_WRIST,
              eps_shoulder: float = EPS_SHOULDER, eps_residual: float = EPS_RESIDUAL
              ) -> np.ndarray:
    """(45,) float64 parameter vector of the kernels (layout in :mod:`._kernels_ur`).

    ``eps_residual <= 0`` switches the FK residual check off.
    """
    kin = _kin(robot)
    arr = kin.arrays()
    A = _rigid_inv(arr["X_model_dh"])  # X_dh0_model
    C = _rigid_inv(arr["X_dh_tool"])  # X_tool_dh6
    return np.concatenate([arr["dh"], arr["q_lower"], arr["q_upper"],
                           A[:3, :3].ravel(), A[:3, 3], C[:3, :3].ravel(), C[:3, 3],
                           [eps_wrist, eps_shoulder, eps_residual]]).astype(np.float64)


def _targets_dh(T: np.ndarray, prm: np.ndarray) -> np.ndarray:
    A, C = np.eye(4), np.eye(4)
    A[:3, :3], A[:3, 3] = prm[18:27].reshape(3, 3), prm[27:30]
    C[:3, :3], C[:3, 3] = prm[30:39].reshape(3, 3), prm[39:42]
    Td = A @ T @ C
    return np.concatenate([Td[..., :3, :3].reshape(*T.shape[:-2], 9), Td[..., :3, 3]], axis=-1)


def _check_T(T: np.ndarray) -> np.ndarray:
    T = np.asarray(T, dtype=np.float64)
    if T.ndim < 2 or T.shape[-2:] != (4, 4):
        raise CapmapInputError(f"poses must have shape (..., 4, 4), got {T.shape}")
    if not np.all(np.isfinite(T)):
        raise CapmapInputError("poses contain NaN or inf")
    return T


def ur_ik(T: np.ndarray, robot: str | RobotKinematics = "ur5", **eps: float
          ) -> tuple[np.ndarray, np.ndarray]:
    """All 8 branches for tool poses ``T`` (..., 4, 4) [m] (tool0 in base_link).

    Returns q (..., 8, 6) [rad] (branch id on axis -2, see the module docstring; rows whose
    mask is False are undefined) and ok (..., 8) bool, the mask of Eq. 3.85.
    """
    T = _check_T(T)
    prm = ur_params(robot, **eps)
    lead = T.shape[:-2]
    tg = np.ascontiguousarray(_targets_dh(T, prm).reshape(-1, 12))
    q, ok = _k.ur_solve_targets(tg, prm)
    return q.reshape(*lead, 8, 6), ok.reshape(*lead, 8)


def ur_fk(q: np.ndarray, robot: str | RobotKinematics = "ur5") -> np.ndarray:
    """(..., 4, 4) pose of the model's tool frame in its base frame for q (..., 6) [rad]."""
    from .kinematics import fk

    return fk(q, _kin(robot))


def _wrap(a: np.ndarray) -> np.ndarray:
    return a - 2 * np.pi * np.floor((a + np.pi) / (2 * np.pi))


def ur_ik_numpy(T: np.ndarray, robot: str | RobotKinematics = "ur5", **eps: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """The same IK as :func:`ur_ik` (8 branches, the full mask), plain vectorised numpy.

    The baseline of ``ura bench capmap``; returns q (n, 8, 6), ok (n, 8) for T (n, 4, 4).
    """
    T = _check_T(T).reshape(-1, 4, 4)
    prm = ur_params(robot, **eps)
    d1, a2, a3, d4, d5, d6 = prm[:6]
    eps_w, eps_s, eps_r = prm[42:45]
    t = _targets_dh(T, prm)
    r = t[:, :9].reshape(-1, 3, 3)
    px, py, pz = (t[:, 9 + i][:, None, None, None] for i in range(3))
    R = {(i, j): r[:, i, j][:, None, None, None] for i in range(3) for j in range(3)}
    sgn = np.array([1.0, -1.0])
    with np.errstate(invalid="ignore", divide="ignore"):
        p5x, p5y = px - d6 * R[0, 2], py - d6 * R[1, 2]
        rxy = np.sqrt(p5x**2 + p5y**2)
        valid = (rxy >= eps_s) & (rxy >= abs(d4))
        th1 = _wrap(np.arctan2(p5y, p5x) + sgn[None, :, None, None]
                    * np.arccos(np.clip(d4 / rxy, -1, 1)) + np.pi / 2)
        c1, s1 = np.cos(th1), np.sin(th1)
        c5 = (px * s1 - py * c1 - d4) / d6
        valid = valid & (np.abs(c5) <= 1.0)
        th5 = sgn[None, None, :, None] * np.arccos(np.clip(c5, -1, 1))
        s5 = np.sin(th5)
        valid = valid & (np.abs(s5) >= eps_w)
        th6 = np.arctan2((-R[0, 1] * s1 + R[1, 1] * c1) / s5, (R[0, 0] * s1 - R[1, 0] * c1) / s5)
        c6, s6 = np.cos(th6), np.sin(th6)
        w = [p - d6 * R[i, 2] + d5 * (s6 * R[i, 0] + c6 * R[i, 1])
             for i, p in enumerate((px, py, pz))]
        v = [c5 * (c6 * R[i, 0] - s6 * R[i, 1]) - s5 * R[i, 2] for i in range(3)]
        X, Y = c1 * w[0] + s1 * w[1], w[2] - d1
        th234 = np.arctan2(v[2], c1 * v[0] + s1 * v[1])
        n2 = X**2 + Y**2
        c3 = (n2 - a2**2 - a3**2) / (2 * a2 * a3)
        valid = valid & (np.abs(c3) <= 1.0) & (n2 >= eps_s**2)
        th3 = sgn[None, None, None, :] * np.arccos(np.clip(c3, -1, 1))
        th2 = np.arctan2(Y, X) - np.arctan2(a3 * np.sin(th3), a2 + a3 * np.cos(th3))
        th4 = _wrap(th234 - th2 - th3)
        shape = th3.shape
        q = np.stack([np.broadcast_to(x, shape) for x in
                      (th1, _wrap(th2), th3, th4, th5, th6)], axis=-1).reshape(-1, 8, 6)
    ok = np.broadcast_to(valid, shape).reshape(-1, 8).copy()
    ok &= np.all((q >= prm[6:12]) & (q <= prm[12:18]), axis=-1)
    if eps_r > 0:
        A = np.eye(4)
        A[:3, :3], A[:3, 3] = prm[18:27].reshape(3, 3), prm[27:30]
        fk = A @ ur_fk(np.nan_to_num(q), robot) @ ur_params_tool(prm)
        err = np.abs(np.concatenate([fk[..., :3, :3].reshape(-1, 8, 9), fk[..., :3, 3]], -1)
                     - t[:, None, :]).max(axis=-1)
        ok &= err <= eps_r
    return q, ok


def ur_params_tool(prm: np.ndarray) -> np.ndarray:
    """(4, 4) X_tool_dh6 from a parameter vector."""
    C = np.eye(4)
    C[:3, :3], C[:3, 3] = prm[30:39].reshape(3, 3), prm[39:42]
    return C
