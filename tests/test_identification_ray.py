"""DE restarts (Eq. 3.17): serial by default; on a local 2-worker Ray the same parameters."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant

from ura.models.registry import add_model
from ura.systems.hardware.emulators import PANDA_HOME, PANDA_LOWER, PANDA_UPPER
from ura.systems.identification.excitation import (
    HiddenTruth,
    fourier_excitation,
    record_real_robot,
)
from ura.systems.identification.identify import eq_3_17, identify_de, model_base, prepare
from ura.systems.identification.regressor import InverseDynamicsModel
from ura.systems.identification.restarts import de_restarts, import_ray

OPTIONS = dict(maxiter=8, popsize=5)


@pytest.fixture(scope="module")
def data():
    plant = MultibodyPlant(0.0)
    add_model(plant, "panda")
    plant.Finalize()
    model = InverseDynamicsModel(plant)
    base = model_base(model, PANDA_LOWER, PANDA_UPPER, num=40)
    t = np.arange(0.0, 2.0, 0.02)
    q, qd, qdd = fourier_excitation(t, PANDA_HOME, f0=0.5, seed=1)
    return prepare(model, record_real_robot(model, HiddenTruth(), t, q, qd, qdd), base)


def test_serial_restarts_keep_the_lowest_eq_3_17(data):
    best, runs = de_restarts(data, [0, 1, 2], **OPTIONS)
    errors = [eq_3_17(r.tau_pred, data.tau) for r in runs]
    assert eq_3_17(best.tau_pred, data.tau) == min(errors)
    assert len(set(np.round(errors, 9))) == 3  # different seeds, different searches
    one = identify_de(data, seed=1, **OPTIONS)
    np.testing.assert_allclose(runs[1].friction.phi, one.friction.phi, rtol=0, atol=1e-12)


def test_missing_ray_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(ImportError, match=r"ura\[distributed\]"):
        import_ray()
    with pytest.raises(ValueError, match="not both"):
        de_restarts(None, [0], workers=2, ray_address="auto")


@pytest.mark.slow
def test_ray_restarts_give_the_serial_parameters(data):
    pytest.importorskip("ray", reason="Ray (the `distributed` extra) is not installed")
    _, serial = de_restarts(data, [0, 1], **OPTIONS)
    _, on_ray = de_restarts(data, [0, 1], workers=2, **OPTIONS)
    for a, b in zip(serial, on_ray, strict=True):
        # seeded DE, same code, one thread: the same floats (1e-12 allows BLAS reordering)
        np.testing.assert_allclose(a.friction.phi, b.friction.phi, rtol=0, atol=1e-12)
        np.testing.assert_allclose(a.beta, b.beta, rtol=0, atol=1e-9)
