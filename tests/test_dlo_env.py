"""The cable-deposition Gymnasium environment (Panda station + TP controller + cable)."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from ura.diagrams.dlo.env import ENV_RANGES, DloDepositionEnv  # noqa: E402


@pytest.fixture(scope="module")
def env() -> DloDepositionEnv:
    return DloDepositionEnv()


def test_env_passes_the_gymnasium_checker(env: DloDepositionEnv) -> None:
    from gymnasium.utils.env_checker import check_env

    check_env(env, skip_render_check=True)


def test_seeded_resets_repeat_and_randomise_through_the_rule(env: DloDepositionEnv) -> None:
    o1, i1 = env.reset(seed=3)
    o2, i2 = env.reset(seed=3)
    o3, i3 = env.reset(seed=4)
    assert np.allclose(o1, o2) and i1 == i2
    assert i3["E_Pa"] != pytest.approx(i1["E_Pa"], rel=1e-6)
    for info in (i1, i3):  # drawn inside the env's stated ranges
        for key, name in (("E_Pa", "youngs_modulus"), ("radius_m", "radius"),
                          ("k_d", "damping")):
            assert ENV_RANGES[name][0] <= info[key] <= ENV_RANGES[name][1], key


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_cable_energy_is_kept_at_the_rules_step(env: DloDepositionEnv, seed: int) -> None:
    """The simulated outcome of the rule's choice: with the gripper held (zero action) for
    0.3 s the cable's total energy (mechanical + dissipated) stays within 5e-3 M g L of its
    start (measured <= 4e-4: the arm settling does a little work); a step above the bound
    would pump energy in (the explicit rows' criterion)."""
    _, info = env.reset(seed=seed)
    ctx = env._cable.GetMyContextFromRoot(env._sim.get_context())
    e0 = float(env._cable.GetOutputPort("energy").Eval(ctx)[4])
    scale = env.params.total_mass * env.params.gravity * env.params.length
    for _ in range(6):
        obs, _, term, _, step_info = env.step(np.zeros(3, np.float32))
        assert not term
        assert not step_info["guard_switched"]  # a held gripper: the rule's step suffices
        ctx = env._cable.GetMyContextFromRoot(env._sim.get_context())
        total = float(env._cable.GetOutputPort("energy").Eval(ctx)[4])
        assert abs(total - e0) < 5e-3 * scale, (info, (total - e0) / scale)


def test_moving_the_gripper_down_towards_the_path_lowers_the_cable(env: DloDepositionEnv) -> None:
    """The cable follows the end effector: commanding -z for 0.5 s lowers the attached end by
    ~10 cm (0.2 m/s, minus the TP controller's lag) and the cable stays finite on the plate."""
    obs, _ = env.reset(seed=0)
    n = env.base.n
    z0 = obs[2]
    for _ in range(10):
        obs, r, term, _, _ = env.step(np.array([0.0, 0.0, -1.0], np.float32))
        assert not term
    pts = obs[: 3 * n].reshape(n, 3)
    assert 0.06 < z0 - pts[0, 2] < 0.11, (z0, pts[0, 2])
    assert pts[:, 2].min() > env.cfg.plate_z - 0.005  # the plate holds it (penalty: < 5 mm)
    assert np.isfinite(r) and r < 0


def test_the_arm_feels_the_cable(env: DloDepositionEnv) -> None:
    """Two-way coupling through the station's ports: the plant receives the cable's reaction on
    the end effector's body, pulling down by about the weight of the hanging part (the cable is
    laid from the end effector down to the plate and along it; the part on the plate rests)."""
    obs, _ = env.reset(seed=0)
    for _ in range(4):  # let the cable settle on the plate
        obs, *_ = env.step(np.zeros(3, np.float32))
    plant = env._station.plant
    pc = plant.GetMyContextFromRoot(env._sim.get_context())
    forces = plant.get_applied_spatial_force_input_port().Eval(pc)
    assert len(forces) == 1 and int(forces[0].body_index) == env._ee_body
    n, p = env.base.n, env.params
    pts = obs[: 3 * n].reshape(n, 3)
    hanging = np.sum(pts[:, 2] > env.cfg.plate_z + 2 * p.radius) / n  # share of masses in air
    weight = p.total_mass * 9.81
    f_z = forces[0].F_Bq_W.translational()[2]
    assert -1.5 * hanging * weight - 0.05 * weight < f_z < -0.5 * hanging * weight


def _push_into_plate(env: DloDepositionEnv) -> tuple[list[float], list[str], float]:
    """Env seed 4 (E = 162 MPa), 12 steps of action -z then 2 of zero: the cable's total
    energy [J] after each step, the integrators used, and M g L [J]."""
    env.reset(seed=4)
    energies, integrators = [], []
    for k in range(14):
        _, _, term, _, info = env.step(np.array([0.0, 0.0, -1.0 if k < 12 else 0.0], np.float32))
        ctx = env._cable.GetMyContextFromRoot(env._sim.get_context())
        energies.append(float(env._cable.GetOutputPort("energy").Eval(ctx)[4]))
        integrators.append(info["integrator"])
    p = env.params
    return energies, integrators, p.total_mass * p.gravity * p.length


def test_energy_guard_keeps_the_stiff_cable_pushed_into_the_plate(env: DloDepositionEnv
                                                                   ) -> None:
    """Issue 17: the rule's explicit step (1.08e-4 s, bound linearised on the laid cable) lets
    the compressed stiff cable's energy jump 0.12 -> 3.5 J (measured, +18 M g L); the env's
    energy guard redoes that step with implicit Euler and keeps it. Tolerance: every step's
    total energy within 0.25 M g L (0.047 J) of the start: the gripper's own work on the cable
    swings it by -0.07..+0.09 M g L (measured, guarded and at dt / 4 alike)."""
    saved = env.cfg.energy_guard
    try:
        env.cfg.energy_guard = None
        raw, raw_integ, scale = _push_into_plate(env)
        env.cfg.energy_guard = saved
        guarded, integ, _ = _push_into_plate(env)
    finally:
        env.cfg.energy_guard = saved
    assert set(raw_integ) == {"explicit"}
    assert max(raw) - raw[0] > 5.0 * scale  # the failure, reproduced
    assert integ[0] == "explicit" and integ[-1] == "implicit"  # the guard switched
    assert max(abs(e - guarded[0]) for e in guarded) < 0.25 * scale, (guarded, scale)
