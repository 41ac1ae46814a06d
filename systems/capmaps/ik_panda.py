"""Franka Panda inverse kinematics with q7 sampled on a grid (beyond the thesis).

The approach is He & Liu's geometric solution (Y. He, S. Liu, "Analytical Inverse
Kinematics for Franka Emika Panda - a Geometrical Solver for 7-DOF Manipulators with
Unconventional Design", ICCCR 2021): fix q7, then the rest is closed form with up to 4
branches per elbow root. This implementation is derived here in the modified-DH frames of
:mod:`.spec` (S = O2 = (0, 0, d1) the shoulder, E = O4 the elbow, W = O5 = O6 the wrist point):

1. from the flange pose and q7: x6 = R_F (c7, -s7, 0), z6 = R_F (s7, c7, 0) (joint 6's
   axis), W = p_F - d_F z_F - a7 x6;
2. q4 from the triangle S-E-W: |W - S|^2 = L24^2 + L46^2 + 2 (K c4 + K' s4) with
   K = d3 d5 + a4 a5, K' = d3 a5 - a4 d5; q4 = atan2(K', K) -+ acos(...) (branch bit i4:
   0 is He & Liu's elbow root; their solver leaves out the mirrored root 1, which lies
   within the joint limits when q4 > -0.467 rad, the arm nearly straight: 13 % of q4's
   range, so it is kept here, else such poses would be missed);
3. joint 5's axis z5 = s6 x6 + c6 y6 lies in the arm plane with (W - S) . z5 =
   d3 c4 - a4 s4 + d5: two q6 roots (branch bit i6);
4. the arm plane's normal z4 = +-(W - S) x z5 / |.|, x4 = z5 x z4, E = W - d5 z5 - a5 x4,
   z3 from E - S = d3 z3 + a4 x3 (y3 = -z4);
5. z3 = (c1 s2, s1 s2, c2): (q1, q2) or (q1 + pi, -q2) (branch bit i12); q3 from x3 in
   frame 2; q5 from x5 = z5 x z6 in frame 4.

Branch id within a q7 sample: 4 i4 + 2 i6 + i12 (up to 8); over a map's q7 grid
(``MapSpec.q7_grid``, the joint's range, both ends included): 8 * (grid index) + 4 i4 +
2 i6 + i12.

Mask: geometric validity (|cos| <= 1 for q4, |D| <= |(u, v)| for q6), numerical stability
(|(u, v)|, |(W - S) x z5| and sin q2 above EPS_SINGULAR; FK residual max-entry error <=
EPS_RESIDUAL) and Franka's joint limits.
"""

from __future__ import annotations

import numpy as np

from . import _kernels_panda as _k
from .kinematics import rigid_inverse as _rigid_inv
from .spec import CapmapInputError, RobotKinematics, robot_kinematics

__all__ = ["EPS_RESIDUAL", "EPS_SINGULAR", "panda_ik", "panda_params", "panda_solve_grid"]

EPS_SINGULAR = 1e-9  # [m or unitless] degenerate geometry below this is rejected
EPS_RESIDUAL = 1e-9  # max entry error of FK(q) vs the target [m, unitless]


def panda_params(robot: str | RobotKinematics = "panda", *, eps_singular: float = EPS_SINGULAR,
                 eps_residual: float = EPS_RESIDUAL) -> np.ndarray:
    """(49,) float64 parameter vector of the kernels (layout in :mod:`._kernels_panda`)."""
    kin = robot_kinematics(robot) if isinstance(robot, str) else robot
    if kin.family != "panda":
        raise CapmapInputError(f"{kin.name} is not a Panda")
    arr = kin.arrays()
    A = _rigid_inv(arr["X_model_dh"])
    C = _rigid_inv(arr["X_dh_tool"])
    return np.concatenate([arr["dh"], arr["q_lower"], arr["q_upper"], A[:3, :3].ravel(),
                           A[:3, 3], C[:3, :3].ravel(), C[:3, 3],
                           [eps_singular, eps_residual, 0.0]]).astype(np.float64)


def _q7(q7: np.ndarray | float) -> np.ndarray:
    q7s = np.atleast_1d(np.asarray(q7, dtype=np.float64))
    if q7s.ndim != 1 or not np.all(np.isfinite(q7s)):
        raise CapmapInputError(f"q7 must be a finite scalar or 1-D array [rad], got {q7!r}")
    return np.ascontiguousarray(q7s)


def panda_ik(T: np.ndarray, q7: np.ndarray | float, **eps: float
             ) -> tuple[np.ndarray, np.ndarray]:
    """IK for tool poses T (..., 4, 4) [m] (panda_hand_tcp in panda_link0), q7 (Q,) [rad].

    Returns q (..., 8 Q, 7) [rad] (branch id 8 j + 4 i4 + 2 i6 + i12 for q7[j]; rows whose
    mask is False are undefined) and ok (..., 8 Q) bool.
    """
    T = np.asarray(T, dtype=np.float64)
    if T.ndim < 2 or T.shape[-2:] != (4, 4) or not np.all(np.isfinite(T)):
        raise CapmapInputError(f"poses must be finite (..., 4, 4), got shape {T.shape}")
    prm = panda_params(**eps)
    q7s = _q7(q7)
    lead = T.shape[:-2]
    A, C = np.eye(4), np.eye(4)
    A[:3, :3], A[:3, 3] = prm[22:31].reshape(3, 3), prm[31:34]
    C[:3, :3], C[:3, 3] = prm[34:43].reshape(3, 3), prm[43:46]
    Td = (A @ T @ C).reshape(-1, 4, 4)
    tg = np.ascontiguousarray(np.concatenate([Td[:, :3, :3].reshape(-1, 9), Td[:, :3, 3]], 1))
    q, ok = _k.panda_solve_targets(tg, q7s, prm)
    K = _k.K_PER_Q7 * len(q7s)
    return q.reshape(*lead, K, 7), ok.reshape(*lead, K)


def panda_solve_grid(centers: np.ndarray, rots: np.ndarray, q7s: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """q (B, P, 8 Q, 7), ok (B, P, 8 Q) for voxel centres (B, 3) [m] x rotations (P, 3, 3)."""
    return _k.panda_solve(np.ascontiguousarray(centers, dtype=np.float64),
                          np.ascontiguousarray(rots, dtype=np.float64), _q7(q7s),
                          panda_params())
