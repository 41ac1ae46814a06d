"""Shared wiring of the hose cell applications (thesis Sec. 1.3).

``add_hose_cell``: one cell = the reduced cell plant (``ura.systems.hose.cell.HoseCellModel``)
feeding the tactile station's own sensing chain (``TactileSensor``, the taxel board the tactile
bench builds per cell, with the readout that inverts the sensor's transfer; the centroid of
Eq. 1.3 computed as ``TactileEstimator`` does,
:class:`~ura.systems.tactile.systems.CentroidEstimator`) and a controller
wired to the cell's ports (``tcp_desired``, ``gripper`` in; ``centroid``, ``tcp_state`` out).
``HoseCellStation``: the station handle the runner needs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from pydrake.systems.framework import DiagramBuilder, LeafSystem

from ura.systems.hose.cell import CellLayout, GraspSpec, HoseCellModel
from ura.systems.hose.fit import HoseSpec
from ura.systems.hose.gonogo import GaugeGeometry, gauge_pins
from ura.systems.hose.spiral import ProbeParams
from ura.systems.tactile import TaxelArrayParams, TaxelReadout
from ura.systems.tactile.systems import CentroidEstimator, TactileSensor
from ura.systems.tactile.taxels import READOUT_PRESSURE_MAP

from ..scenario import Scenario, ScenarioError

HW_MISSING = ("{}: simulation only: the hardware hose cell needs the UR5e's Cartesian TCP "
              "interface (the tactile station's hardware wrist is the 3-joint bench) and a hose "
              "scene for the emulated tactile board; neither exists yet")
CONTROL_PERIOD = 0.02  # [s] controllers, the cell model and the taxel board (50 Hz)


@dataclass
class HoseCellStation:
    """Station handle (``StationProtocol``) of the simulated hose cell: no plant, no meshcat."""

    diagram: Any = None
    backend: str = "simulation"
    plant: Any = None
    scene_graph: Any = None
    visualizer: Any = None
    hardware_ports: dict[str, object] = field(default_factory=dict)
    lcm: Any = None
    robots: dict[str, Any] = field(default_factory=dict)


@dataclass
class CellHandles:
    """The systems of one cell."""

    model: HoseCellModel
    sensor: TactileSensor
    estimator: CentroidEstimator


def add_hose_cell(builder: DiagramBuilder, name: str, layout: CellLayout, hose: HoseSpec,
                  grasp: GraspSpec, *, seed: int, noise_std: float,
                  period: float = CONTROL_PERIOD, **model_kw: Any) -> CellHandles:
    """Cell model + taxel board + estimator, named ``<name>.*``."""
    model = builder.AddNamedSystem(f"{name}.cell", HoseCellModel(
        layout, hose, grasp, period=period, **model_kw))
    params = TaxelArrayParams(variant=grasp.pad_variant, seed=seed, noise_std=noise_std)
    sensor = builder.AddNamedSystem(f"{name}.tactile_sensor",
                                    TactileSensor(params, 1.0 / period))
    readout = TaxelReadout(params, pressure_map=READOUT_PRESSURE_MAP, allow_saturation=True)
    est = builder.AddNamedSystem(f"{name}.tactile_estimator", CentroidEstimator(readout))
    builder.Connect(model.GetOutputPort("pressure_field"), sensor.GetInputPort("pressure_field"))
    builder.Connect(sensor.GetOutputPort("tactile_counts"), est.GetInputPort("tactile_counts"))
    return CellHandles(model, sensor, est)


def spec_of(scenario: Scenario) -> Any:
    """The scenario's hose settings (its ``app`` section)."""
    from ..scenario_hose import HoseCellSpec

    if not isinstance(scenario.app, HoseCellSpec):
        raise ScenarioError(f"scenario '{scenario.name}': not a hose cell application")
    return scenario.app


def hose_of(spec: Any, inner_diameter: float | None = None) -> HoseSpec:
    """HoseSpec of the settings (inner diameter [m], default the nominal one)."""
    d = spec.nominal_id_mm * 1e-3 if inner_diameter is None else inner_diameter
    return HoseSpec(d, spec.outer_diameter_mm * 1e-3, spec.hose_E, spec.hose_nu, spec.mu_pin)


def grasp_of(spec: Any) -> GraspSpec:
    return GraspSpec(clamp_force=spec.clamp_force)


def probe_of(spec: Any) -> ProbeParams:
    return ProbeParams(C_It=spec.C_It_mm * 1e-3, insert_speed=spec.insert_speed,
                       period=CONTROL_PERIOD)


def gauge_of(spec: Any) -> GaugeGeometry:
    """Where the pins engage (standoff + the countersunk block's 20 mm), the column, k_shear."""
    g = grasp_of(spec)
    return GaugeGeometry(spec.standoff_mm * 1e-3 + 0.020, g.column_length,
                         g.k_shear(hose_of(spec)))


def pins_of(spec: Any) -> tuple[float, float]:
    """(Go pin, No-Go pin) [m]: the settings', else ``gonogo.gauge_pins`` (guard-banded)."""
    go, nogo = gauge_pins(hose_of(spec), gauge_of(spec), spec.nominal_id_mm * 1e-3,
                          spec.tolerance_mm * 1e-3)
    return (spec.go_pin_mm * 1e-3 if spec.go_pin_mm > 0 else go,
            spec.nogo_pin_mm * 1e-3 if spec.nogo_pin_mm > 0 else nogo)


def wire_controller(builder: DiagramBuilder, cell: CellHandles, ctrl: LeafSystem) -> None:
    """Controller <-> cell: tcp_desired, gripper in; centroid, tcp_state out."""
    builder.Connect(ctrl.GetOutputPort("tcp_desired"), cell.model.GetInputPort("tcp_desired"))
    builder.Connect(ctrl.GetOutputPort("gripper"), cell.model.GetInputPort("gripper"))
    builder.Connect(cell.estimator.GetOutputPort("centroid"), ctrl.GetInputPort("centroid"))
    builder.Connect(cell.model.GetOutputPort("tcp_state"), ctrl.GetInputPort("tcp_state"))


__all__ = ["CONTROL_PERIOD", "HW_MISSING", "CellHandles", "CentroidEstimator", "HoseCellStation",
           "add_hose_cell", "gauge_of", "grasp_of", "hose_of", "pins_of", "probe_of", "spec_of",
           "wire_controller"]
