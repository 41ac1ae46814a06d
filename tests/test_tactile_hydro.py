"""Taxel pressures from the plant's hydroelastic contact vs the Hertz line contact.

A rigid cylinder (R = 2 mm) on a bare compliant-hydroelastic box pad, 3 mm thick (the Hand-E
pad's thickness), whose modulus E_h is chosen so that the hydroelastic strip has Hertz's
half-width at F_ref = 10 N for silicone E = 2 MPa, nu = 0.47 (``winkler_equivalent_modulus``).
Hydroelastic is the elastic-foundation model (parabolic strip, a ~ F^(1/3)), not Hertz
(elliptic, a ~ F^(1/2)); the tolerances below are what that difference allows (see
``contact_sampling``): half-width within 8 % at F_ref and 15 % at half and twice the load,
peak 1.0-1.35 x p_max (3 pi / 8 = 1.18 at F_ref), the normalised profiles within 0.15 p_max
RMS at F_ref (0.25 at half / twice the load, where the widths have drifted apart); force
and position exact to the mesh.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.framework import DiagramBuilder

from ura.models.hande import TACTILE_PADS
from ura.systems.tactile import TaxelArrayParams, TaxelReadout, line_fit
from ura.systems.tactile.contact_sampling import (
    pressure_at,
    shear_shift,
    surface_samples,
    winkler_equivalent_modulus,
)
from ura.systems.tactile.hertz import JOHNSON_FACTOR, HertzLineContact
from ura.systems.tactile.hydro import HydroelasticPadSampler, pad_geometry_ids
from ura.systems.tactile.objects import bench_pad_sdf, cylinder_link, model_sdf
from ura.systems.tactile.systems import TactileSensor

R, T_PAD, E_SILI, NU = 2.0e-3, 3.0e-3, 2.0e6, 0.47
E_STAR = E_SILI / (1 - NU**2)
PAD = TACTILE_PADS["5x5"]
L = PAD.size[1]
F_REF = 10.0
LINE = np.linspace(-3e-3, 3e-3, 1201)


@pytest.fixture(scope="module")
def bench():
    E_h = winkler_equivalent_modulus(E_STAR, R, L, F_REF, T_PAD)
    b = DiagramBuilder()
    plant, sg = AddMultibodyPlant(MultibodyPlantConfig(
        time_step=1e-3, contact_model="hydroelastic_with_fallback",
        use_sampled_output_ports=False), b)
    p = Parser(plant)
    p.AddModelsFromString(bench_pad_sdf(E_h, T_PAD), "sdf")
    p.AddModelsFromString(model_sdf("cyl", cylinder_link("cyl", R, 0.03, 0.01, 1.0, (1, 0, 0, 1),
                                                    resolution_hint=1e-4), "test"), "sdf")
    plant.Finalize()
    frame = plant.GetFrameByName("pad_surface")
    ids = pad_geometry_ids(plant, sg, frame)
    samplers = {}
    for name, pts in (("taxels", PAD.taxel_positions()),
                      ("line_x", np.stack([LINE, np.zeros_like(LINE)], 1))):
        s = b.AddNamedSystem(name, HydroelasticPadSampler(plant, frame, ids, pts))
        b.Connect(plant.get_contact_results_output_port(), s.get_input_port(0))
        b.Connect(plant.get_body_poses_output_port(), s.get_input_port(1))
        samplers[name] = s
    sensor = b.AddSystem(TactileSensor(TaxelArrayParams(seed=3)))
    b.Connect(samplers["taxels"].GetOutputPort("pressure_field"),
              sensor.GetInputPort("pressure_field"))
    diagram = b.Build()
    ctx = diagram.CreateDefaultContext()
    return diagram, ctx, plant, samplers, sensor, E_h


def _place(bench, delta: float, phi: float = 0.0, offset: float = 0.0) -> None:
    diagram, ctx, plant, *_ = bench
    pc = plant.GetMyMutableContextFromRoot(ctx)
    n = np.array([math.cos(phi), math.sin(phi), 0.0])
    X = RigidTransform(RotationMatrix.MakeZRotation(math.pi / 2 + phi),
                       offset * n + [0, 0, R - delta])
    plant.SetFreeBodyPose(pc, plant.GetBodyByName("cyl"), X)


def _eval(bench, sampler: str, port: str):
    diagram, ctx, plant, samplers, *_ = bench
    s = samplers[sampler]
    return s.GetOutputPort(port).Eval(s.GetMyContextFromRoot(ctx))


@pytest.mark.parametrize("load", [0.5, 1.0, 2.0])
def test_centred_cylinder_matches_hertz_width_peak_shape(bench, load: float) -> None:
    E_h = bench[-1]
    a_ref = math.sqrt(4 * F_REF * R / (math.pi * L * E_STAR))
    # indentation for the wanted load on the parabolic strip: F/L = (2/3) (E_h/(t/2)) a^3 / R
    a_w = (1.5 * load * F_REF / L * R * T_PAD / 2 / E_h) ** (1 / 3)
    _place(bench, a_w**2 / (2 * R))
    F = float(_eval(bench, "line_x", "normal_force")[0])
    assert F == pytest.approx(load * F_REF, rel=0.03)
    profile = np.asarray(_eval(bench, "line_x", "taxel_pressure"))
    hz = HertzLineContact(F, R, E_STAR, pad_size=PAD.size, factor=JOHNSON_FACTOR)
    a_h, p_h = float(hz.half_width), float(hz.max_pressure)
    support = LINE[profile > 1e-3 * profile.max()]
    a_hyd = 0.5 * (support.max() - support.min())
    tol = 0.08 if load == 1.0 else 0.15
    assert a_hyd == pytest.approx(a_h, rel=tol)
    if load == 1.0:
        assert a_h == pytest.approx(a_ref, rel=0.03)
    assert 1.0 <= profile.max() / p_h <= 1.35
    u = LINE / a_hyd
    hyd_n = profile / F
    hz_n = np.asarray(hz(LINE, np.zeros_like(LINE))) / F
    rms = np.sqrt(np.mean((hyd_n - hz_n)[np.abs(u) <= 1.5] ** 2)) / (p_h / F)
    assert rms < (0.15 if load == 1.0 else 0.25)
    # symmetric about the axis
    assert abs(float(np.sum(LINE * profile) / np.sum(profile))) < 2e-5


def test_off_centre_and_angled_cable_gives_the_right_map(bench) -> None:
    phi, d = math.radians(12.0), 2.0e-3
    _place(bench, 0.15e-3, phi, d)
    c = np.asarray(_eval(bench, "taxels", "pressure_centroid"))
    # the strip's centroid lies on the cable line x cos(phi) + y sin(phi) = d
    assert c @ [math.cos(phi), math.sin(phi)] == pytest.approx(d, abs=2e-5)
    sensor = bench[4]
    # the sensor model fed with the sampled hydroelastic field (what TactileSensor does)
    counts = sensor.model.counts(_eval(bench, "taxels", "pressure_field"))[0]
    ro = TaxelReadout(TaxelArrayParams(seed=3))
    act = ro.activation(counts[None])
    w = np.where(ro.active_mask(act), act, 0.0)
    fit = line_fit(w, PAD.taxel_positions())
    assert math.degrees(float(fit.angle[0])) == pytest.approx(12.0, abs=2.5)
    assert float(fit.offset[0]) == pytest.approx(d, abs=0.4e-3)
    taxels = np.asarray(_eval(bench, "taxels", "taxel_pressure"))
    assert taxels.shape == (25,) and np.all(taxels >= 0)


def test_no_contact_gives_none_and_zeros(bench) -> None:
    _place(bench, -1.0e-3)
    assert _eval(bench, "taxels", "pressure_field") is None
    assert float(_eval(bench, "taxels", "normal_force")[0]) == 0.0
    assert np.all(np.isnan(_eval(bench, "taxels", "pressure_centroid")))


def test_pure_sampling_math_and_shear_shift() -> None:
    V = np.array([[0, 0, 0], [1e-3, 0, 0], [0, 1e-3, 0], [1e-3, 1e-3, 0]], float)
    p = np.array([0.0, 1e5, 1e5, 2e5])
    tris = np.array([[0, 1, 3], [0, 3, 2]])
    s = surface_samples(V, p, tris)
    assert float(np.sum(s.area)) == pytest.approx(1e-6)
    assert float(np.sum(s.pressure * s.area)) == pytest.approx(1e5 * 1e-6)  # mean of a plane
    q = pressure_at(np.array([[0.5e-3, 0.5e-3], [2e-3, 0]]), V, p, tris)
    assert q == pytest.approx([1e5, 0.0])
    moved = shear_shift(s, np.array([20.0, 0.0]), 1.0e5)
    assert np.asarray(moved.points)[:, 0] - np.asarray(s.points)[:, 0] == pytest.approx(2e-4)
    with pytest.raises(ValueError, match="non-finite"):
        surface_samples(V, np.array([0, np.nan, 0, 0]), tris)
