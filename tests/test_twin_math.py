"""Digital-twin math (thesis Sec. 3.2.3): Eq. 3.19, 3.20, 3.21-3.24, the joint model and the
recursive estimator."""

from __future__ import annotations

import numpy as np

from ura.systems.identification.twin_math import (
    JointDrive,
    actions_to_parameters,
    parameters_to_actions,
    pearson_eq_3_19,
    reward_eq_3_20,
    rpem_update,
    step_joints,
    step_joints_stribeck,
)

DRIVE = JointDrive([1.5, 0.4], [50.0, 15.0])


def test_eq_3_19_is_scale_invariant_and_phase_sensitive():
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    a = np.sin(t)
    c = pearson_eq_3_19(np.column_stack([a, a, a]),
                        np.column_stack([3 * a, np.sin(t + np.pi / 3), -a]))
    np.testing.assert_allclose(c, [1.0, 0.5, -1.0], atol=1e-12)
    assert pearson_eq_3_19(np.zeros((5, 1)), np.ones((5, 1)))[0] == 0.0  # no energy: 0
    assert abs(reward_eq_3_20(np.array([1.0, 2.0, 9.0]), np.array([0.5, 2.5, 0.0]), 2)
               + 0.5) < 1e-12  # only the active joints count


def test_eq_3_22_to_3_24_log_scaling_round_trip():
    mu = np.array([1.0, 37.0, 999.0, 0.3])
    zeta = np.array([5.0, 1.0, 250.0, 1000.0])
    a = parameters_to_actions(mu, zeta)
    assert a.shape == (16,) and np.all(np.abs(a) <= 1 + 1e-12)
    mu2, zeta2 = actions_to_parameters(a)
    np.testing.assert_allclose(mu2, mu, rtol=1e-12)
    np.testing.assert_allclose(zeta2, zeta, rtol=1e-12)
    # the corners: all -1 -> 0; all +1 -> 10^3 (Eq. 3.22-3.24)
    np.testing.assert_allclose(actions_to_parameters(np.ones(8)), [[1e3] * 2] * 2)
    np.testing.assert_allclose(actions_to_parameters(-np.ones(8)), [[0.0] * 2] * 2)


def test_joint_model_sticks_and_slips_like_coulomb_friction():
    zeta, mu = np.array([10.0, 2.0]), np.array([30.0, 1.0])
    # a reference whose drive torque K u (25 N m) is below mu (30 N m) never moves joint 1
    v, _ = step_joints(DRIVE, np.zeros(2), np.array([0.5, 0.5]), zeta, mu, 1.0, 1000)
    assert v[0] == 0.0
    # joint 2 reaches the slip steady state (K u - mu) / (K + zeta)
    np.testing.assert_allclose(v[1], (15 * 0.5 - 1.0) / 17.0, rtol=1e-9)


def test_sensitivity_matches_finite_differences():
    rng = np.random.default_rng(2)
    theta = np.array([[1.2, 0.8], [0.5, 0.2]])
    v, S = np.zeros(2), np.zeros((2, 2))
    u = 0.6 * np.sin(np.arange(80) * 0.1)[:, None] * np.ones(2)
    for uk in u:
        v, S = step_joints(DRIVE, v, uk, *(10.0 ** theta.T), 0.01, 10, S)
    for p in range(2):
        d = np.zeros((2, 2))
        d[:, p] = 1e-6
        vp, vm = np.zeros(2), np.zeros(2)
        for uk in u:
            vp, _ = step_joints(DRIVE, vp, uk, *(10.0 ** (theta + d).T), 0.01, 10)
            vm, _ = step_joints(DRIVE, vm, uk, *(10.0 ** (theta - d).T), 0.01, 10)
        # central differences: O(1e-12) truncation + rounding of v / 1e-6
        np.testing.assert_allclose(S[:, p], (vp - vm) / 2e-6, rtol=1e-4, atol=1e-8)
    assert rng is not None


def test_recursive_estimator_recovers_damping_and_friction_offline():
    zeta, mu = np.array([40.0, 8.0]), np.array([18.0, 3.0])
    rng = np.random.default_rng(0)
    v_real, v_sim, S = np.zeros(2), np.zeros(2), np.zeros((2, 2))
    theta, P = np.zeros((2, 2)), np.tile(0.5 * np.eye(2), (2, 1, 1))
    u_prev = np.zeros(2)
    for k in range(1500):  # 15 s at 100 Hz
        u = np.array([0.5, 0.8]) * np.sin(2 * np.pi * np.array([1.0, 1.4]) * k * 0.01)
        v_real, _ = step_joints(DRIVE, v_real, u_prev, zeta, mu, 0.01, 40)
        v_sim, S = step_joints(DRIVE, v_sim, u_prev, *(10.0 ** theta.T), 0.01, 10, S)
        e = v_real + 1e-3 * rng.standard_normal(2) - v_sim
        theta, P = rpem_update(theta, P, S, e, np.array([True, True]))
        u_prev = u
    # 10 % covers the twin's coarser step (1 ms vs the robot's 0.25 ms) and the noise
    np.testing.assert_allclose(10.0 ** theta[:, 0], zeta, rtol=0.1)
    np.testing.assert_allclose(10.0 ** theta[:, 1], mu, rtol=0.1)
    # masked joints keep their parameters
    t2, _ = rpem_update(theta, P, S, np.ones(2), np.array([False, False]))
    np.testing.assert_array_equal(t2, theta)


def test_estimator_covariance_stays_positive_definite_and_bounded():
    # poorly exciting regressors (nearly collinear, as while a joint sticks) for many steps:
    # plain RLS loses definiteness by rounding and forgetting winds it up; the bounds hold
    rng = np.random.default_rng(3)
    theta, P = np.zeros((1, 2)), 0.5 * np.eye(2)[None]
    for _ in range(20000):
        psi = np.array([[1e-4, 0.4]]) * (1 + 1e-9 * rng.standard_normal(2))
        theta, P = rpem_update(theta, P, psi, 1e-3 * rng.standard_normal(1), np.array([True]))
    w = np.linalg.eigvalsh(P[0])
    assert np.all(w >= 1e-7 * (1 - 1e-9)) and np.all(w <= 1.0 * (1 + 1e-9))
    np.testing.assert_allclose(P[0], P[0].T, rtol=0, atol=1e-15)


def test_stribeck_robot_joint_breaks_away_at_static_friction():
    zeta, mu = np.array([10.0, 3.0]), np.array([6.0, 2.0])
    v0, u = np.array([0.3, -0.2]), np.array([0.5, -0.5])
    # mu_s = mu: the twin's Coulomb model, to rounding
    v_c, _ = step_joints(DRIVE, v0, u, zeta, mu, 0.01, 40)
    v_s = step_joints_stribeck(DRIVE, v0, u, zeta, mu, mu, np.full(2, 0.05), 0.01, 40)
    np.testing.assert_allclose(v_s, v_c, rtol=0, atol=1e-12)
    # at rest, a drive torque K u between mu and mu_s = 1.5 mu: Coulomb slips, Stribeck sticks
    u = 1.2 * mu / DRIVE.gain
    v_c, _ = step_joints(DRIVE, np.zeros(2), u, zeta, mu, 0.01, 40)
    v_s = step_joints_stribeck(DRIVE, np.zeros(2), u, zeta, mu, 1.5 * mu, np.full(2, 0.05),
                               0.01, 40)
    assert np.all(v_c > 0) and np.all(np.abs(v_s) < 1e-15)  # the stick branch: v = 0
    # a drive torque above mu_s breaks it away
    v_s = step_joints_stribeck(DRIVE, np.zeros(2), 2.0 * mu / DRIVE.gain, zeta, mu, 1.5 * mu,
                               np.full(2, 0.05), 0.01, 40)
    assert np.all(v_s > 0)
