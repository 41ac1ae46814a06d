"""The cable-deposition Gymnasium environment (Panda station + TP controller + cable)."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from ura.diagrams.dlo.env import DloDepositionEnv  # noqa: E402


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
    for info in (i1, i3):  # the rule: explicit below half the bound, or implicit
        assert info["integrator"] == "implicit" or info["dt_s"] <= 0.5 * info["bound_s"] * 1.001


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
