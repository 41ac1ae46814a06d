"""Grasp and lift with the minimum clamping force (thesis Sec. 1.4.4, Eq. 1.21, Table 1.3).

``build_grasp_and_lift_diagram``: one bench cell per trial. Each trial grasps a *drawn* real
object of Table 1.3 (``objects``: cables R = 1, 2, 3 mm, aluminium tube), seeded from the
distributions of :mod:`ura.systems.tactile.lift_objects` (length over the Table 1.3 range,
linear density from PVC-wire datasheets, silicone-object friction, cable bending stiffness;
sources there). The grasped 6 cm segment lies on two supports between the open fingers; a
cable's two halves hang from its ends as chains of ``chain_links`` links with bending springs
(their total mass is that of the drawn length), the tube is one rigid body of its whole length.
The pads are the Hand-E's compliant-hydroelastic silicone; the object is rigid-hydroelastic;
Drake's friction combination gets the drawn mu (``object_mu_for``).

The controller (:class:`~ura.diagrams.tactile.alignment.TactileTaskController`,
``task="lift"``) re-executes the pipeline per trial as in the thesis: probing close,
closed-form Hertz fit + sixth-order regressor; target force per finger from Eq. 1.21 with the
*nominal* object (mean of every distribution), F_n = F_g / (2 mu) (1 + margin), where the
margin level's basis (``margin_basis``) is by default the heaviest nominal object of the length
range (thesis: "a 10 % increase over the maximum clamping force observed in the dataset");
target pressure = Hertz tactile pressure of that force; close with the feedforward + pressure
feedback loop (Fig. 1.25; ``pressure_loop``: "ff_p", the thesis' P loop, or "ff_pi"); lift by
``lift_height``, carry by ``carry_distance`` slowly (0.35 s raised cosines, peak acceleration
< 0.1 g), hold.

Success: the grasped segment's displacement relative to the pad between the start of the lift
and the end stays below ``slip_threshold`` (default 1 mm; a dropped object falls > 10 mm). The
rates are a prediction: nothing in the plant is Eq. 1.21 (the grasp holds or slips by the
hydroelastic contact's friction under the true load, with the force the tactile loop actually
reaches). Metrics: per trial the drawn object, the Eq. 1.21 minimum of the *true* object,
target and achieved normal force, slip, success; per object and level the simulated rate, its
95 % Wilson interval, the thesis' rate (Table 1.3) and the "ideal" rate (share of trials whose
target met the true Eq. 1.21 requirement: what a perfect force loop would give). Per trial
also ``p_hold_over_target`` (the pressure loop's tracking), ``F_achieved_over_target`` (the
true force's: tracking x Hertz calibration), ``target_clipped`` (target pressure below the
probed range: feedforward at its lowest pressure) and ``target_below_sensor_floor`` (the
target force under the Eq. 1.5 feature's floor ``sensor_floor``, computed from the sensor
model by ``sensor_floor.contact_force_floor``: the loop cannot see such a target).

Cost: ~2 s of CPU per trial on one core (1.9 s simulated at a 2 ms plant step): the
reproduction (20 trials x 4 objects x 2 levels = 160 cells) is the scenario default.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydrake.geometry import AddContactMaterial, Box, Meshcat, ProximityProperties
from pydrake.lcm import DrakeLcm
from pydrake.math import RigidTransform
from pydrake.multibody.plant import CoulombFriction
from pydrake.multibody.tree import RevoluteSpring
from pydrake.systems.framework import DiagramBuilder

from ura.models.hande import PAD_MU
from ura.systems.tactile import minimum_clamping_force, weight_of
from ura.systems.tactile.lift_objects import (
    LIFT_OBJECTS,
    DrawnObject,
    chain_springs,
    lift_object_sdf,
)
from ura.systems.tactile.sensor_floor import contact_force_floor

from ..app import AppDiagram, add_logger
from ..scenario import Scenario, ScenarioError
from ..scenario_tactile import TactileSpec, loop_integral_time
from .alignment import (
    CARRY,
    CONTROL_PERIOD,
    DONE,
    FAILED,
    HOLD,
    LIFT,
    LOG_COLUMNS,
    TactileTaskController,
    TaskTiming,
    connect_controller,
    pad_kinematics,
)
from .apps import _spec
from .bench import X_W_object, cell_origin
from .station import SimCells, TactileStation, make_tactile_station

HW_PROBE_INDENTATION = 1.5e-3  # [m] hardware probe travel past first contact (per finger)

SUPPORT_X = 0.022  # [m] support blocks under the object's ends, outside the fingers (+-12.5 mm)
# Thesis Table 1.3 success rates [%] (P_mean, P_mean + 10 %).
THESIS_TABLE_1_3 = {"cable_r1": (80.0, 100.0), "cable_r2": (76.0, 100.0),
                    "cable_r3": (95.0, 100.0), "al_tube": (60.0, 100.0)}


@dataclass(frozen=True)
class LiftTrial:
    """One seeded trial: object name, force margin, the drawn (true) object, the nominal one
    the controller assumes and the basis of the margin (``margin_basis``)."""

    obj: str
    margin: float
    true: DrawnObject
    nominal: DrawnObject
    basis: DrawnObject

    @property
    def mass(self) -> float:
        return self.true.mass

    @property
    def mu(self) -> float:
        return self.true.mu

    @property
    def mass_nominal(self) -> float:
        return self.nominal.mass

    @property
    def mu_nominal(self) -> float:
        return self.nominal.mu

    @property
    def F_min_nominal(self) -> float:
        """[N] Eq. 1.21 of the nominal object."""
        return float(minimum_clamping_force(weight_of(self.nominal.mass), self.nominal.mu))

    @property
    def F_target(self) -> float:
        """[N] per finger: Eq. 1.21 of the nominal object (margin 0) or of the basis object
        times (1 + margin)."""
        b = self.nominal if self.margin == 0 else self.basis
        return float(minimum_clamping_force(weight_of(b.mass), b.mu, self.margin))

    @property
    def F_min_true(self) -> float:
        """[N] Eq. 1.21 of the true (drawn) object."""
        return float(minimum_clamping_force(weight_of(self.true.mass), self.true.mu))


def lift_trials(spec: TactileSpec) -> list[LiftTrial]:
    """Seeded trials: for each object, ``lift_trials`` drawn objects, each run at every force
    margin (paired: the same objects at both levels)."""
    if spec.margin_basis not in ("max", "mean"):
        raise ScenarioError(f"tactile[0].margin_basis: {spec.margin_basis!r} is not 'max' or "
                            "'mean'")
    rng = np.random.default_rng(spec.seed)
    out = []
    for name in spec.objects:
        if name not in LIFT_OBJECTS:
            raise ScenarioError(f"grasp_and_lift: unknown object {name!r}; known: "
                                f"{sorted(LIFT_OBJECTS)}")
        o = LIFT_OBJECTS[name]
        nominal = o.nominal()
        basis = o.heaviest_nominal() if spec.margin_basis == "max" else nominal
        for _ in range(spec.lift_trials):
            true = o.draw(rng)
            for margin in spec.force_margins:
                out.append(LiftTrial(name, float(margin), true, nominal, basis))
    return out


def object_mu_for(mu_combined: float, mu_pad: float = PAD_MU) -> float:
    """mu_o with 2 mu_p mu_o / (mu_p + mu_o) = mu_combined (Drake's friction combination)."""
    if not 0 < mu_combined < 2 * mu_pad:
        raise ValueError(f"combined mu {mu_combined!r} not reachable with pad mu {mu_pad!r}")
    return mu_combined * mu_pad / (2 * mu_pad - mu_combined)


def _add_supports(plant, k: int, radius: float) -> None:
    props = ProximityProperties()
    AddContactMaterial(friction=CoulombFriction(0.3, 0.3), properties=props)
    top = cell_origin(k)[2] - radius
    for side in (-1, 1):
        X = RigidTransform(cell_origin(k) * [1, 1, 0] + [side * SUPPORT_X, 0.0, top - 0.005])
        plant.RegisterCollisionGeometry(plant.world_body(), X, Box(0.008, 0.02, 0.01),
                                        f"support_{k}_{side}", props)
        plant.RegisterVisualGeometry(plant.world_body(), X, Box(0.008, 0.02, 0.01),
                                     f"support_{k}_{side}", np.array([0.6, 0.5, 0.4, 1.0]))


def _z_index(plant, instance, body) -> int:
    """Index of the floating body's world z in the instance's state vector."""
    full = np.arange(plant.num_positions(), dtype=float)
    idx = plant.GetPositionsFromArray(instance, full)
    return int(np.flatnonzero(idx == body.floating_positions_start() + 6)[0])


def build_grasp_and_lift_diagram(scenario: Scenario, meshcat: Meshcat | None = None,
                                 hardware: bool = False,
                                 lcm: DrakeLcm | str | None = None, *,
                                 hw: Any = None) -> AppDiagram:
    """Grasp-and-lift trials (module docstring). ``hardware=True`` (with ``hw``: the device
    ports and the calibration table, ``tactile_hardware.TactileHardwareOptions``): one cell on the
    hardware station, the same controller with the calibrated Hertz model of the table
    (no probing force needed) and no simulated F/T noise; with the LCM wrist it lifts and
    carries, without one the lift becomes a hold (no arm) with a slip watch."""
    spec = _spec(scenario)
    trials = lift_trials(spec)
    if not trials:
        raise ScenarioError("grasp_and_lift: no trials (objects / lift_trials / force_margins)")
    if any(m < 0 for m in spec.force_margins) or not spec.slip_threshold > 0:
        raise ScenarioError("grasp_and_lift: force_margins must be >= 0, slip_threshold > 0")
    if not 1 <= spec.chain_links <= 20:
        raise ScenarioError(f"tactile[0].chain_links must be in [1, 20], got {spec.chain_links}")
    try:
        Ti = loop_integral_time(spec)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from exc
    if not hardware:
        return _sim_app(scenario, meshcat, spec, trials, Ti)
    from .hardware import HW_TIMING, grasp_cell, hardware_station

    builder = DiagramBuilder()
    station, hwo = hardware_station(scenario, hw, "grasp_and_lift", grasp_cell)
    cell = hwo.extras["cell"]
    task = "lift" if station.devices.get("wrist") is not None else "hold"
    builder.AddSystem(station.diagram)
    ctrls, loggers = _add_controllers(
        builder, station, spec, [(cell["radius"], cell["target_force"], 0.0, cell["hertz"])],
        hwo.pad_kinematics, HW_TIMING, task, Ti, scenario.log_period, offset=0, hardware=True)
    for n in ("hertz_normal_force", "centroid", "finger_state", "fault"):
        loggers[f"{n}_0"] = add_logger(builder, station.port(0, n), f"{n}_0",
                                       scenario.log_period)
    from .hardware import grasp_hardware_metrics

    return AppDiagram(builder.Build(), station, controllers=ctrls,  # type: ignore[arg-type]
                      loggers=loggers,
                      metrics=lambda data: grasp_hardware_metrics(data, cell, spec),
                      extras={"station": station, "cell": cell, "timing": HW_TIMING,
                              "task": task, "t_final": HW_TIMING.total(task) + 0.05})


def _add_controllers(builder: DiagramBuilder, station: Any, spec: TactileSpec,
                     cells: list[tuple[float, float, float, Any]], pad: tuple, timing: TaskTiming,
                     task: str, Ti: float, period: float, *, offset: int,
                     hardware: bool) -> tuple[dict[str, Any], dict[str, Any]]:
    """One TactileTaskController per cell (radius, target force, force noise, Hertz model or
    None) wired to station cell k; controllers and loggers are keyed by the global cell index
    ``offset + k`` (so batches' logs merge), and seeded by it."""
    R_WP0, h, L = pad
    loggers, ctrls = {}, {}
    for k, (radius, F_target, noise, hertz) in enumerate(cells):
        g = offset + k
        ctrl = builder.AddNamedSystem(f"cell{g}.grasp", TactileTaskController(
            radius, F_target, max_indentation=HW_PROBE_INDENTATION if hardware
            else spec.lift_max_indentation, R_WP0=R_WP0, h=h, pad_length=L, task=task,
            timing=timing, lift_height=spec.lift_height, carry_distance=spec.carry_distance,
            force_noise_std=noise, integral_time=Ti, seed=spec.seed + g, hertz=hertz))
        connect_controller(builder, station, k, ctrl)
        ctrls[f"cell{g}"] = ctrl
        loggers[f"task_{g}"] = add_logger(builder, ctrl.GetOutputPort("task_log"),
                                          f"task_{g}", period)
        loggers[f"wrist_{g}"] = add_logger(builder, station.port(k, "wrist_state"),
                                           f"wrist_{g}", period)
    return ctrls, loggers


#: Cells per diagram. Drake's direct-feedthrough analysis at Build grows ~n^4 with the cells
#: of one plant (16 cells ~2 s, 48 cells ~40 s, 160 cells beyond an hour), so a larger
#: reproduction runs as consecutive batches of this many cells (AppDiagram.batches), each its
#: own plant: the cells never interact, and every per-cell seed is the global cell index, so
#: the batched run computes what one diagram would.
CELLS_PER_BATCH = 16
SIM_TIMING = TaskTiming(lift=0.35, carry=0.35, hold=0.15)


def _sim_app(scenario: Scenario, meshcat: Meshcat | None, spec: TactileSpec,
             trials: list[LiftTrial], Ti: float) -> AppDiagram:
    """The simulated trials as batches of CELLS_PER_BATCH cells (batch 0 visualised)."""
    z_cols: list[int] = []
    floors: dict[str, Any] = {}
    n_batches = math.ceil(len(trials) / CELLS_PER_BATCH)

    def metrics(data: dict[str, np.ndarray]) -> dict[str, Any]:
        if len(data["time"]) == 0:
            return {}
        return lift_metrics(data, trials[:len(z_cols)], spec, z_cols, floors)

    def plot(path: Path, data: dict[str, np.ndarray], title: str) -> Path:
        return plot_lift(Path(path), data, trials[:len(z_cols)], spec, title, z_cols)

    def batch(b: int) -> AppDiagram:
        offset = b * CELLS_PER_BATCH
        part = trials[offset:offset + CELLS_PER_BATCH]
        station = _sim_station(scenario, meshcat if b == 0 else None, spec, part, SIM_TIMING,
                               seed_offset=offset)
        builder = DiagramBuilder()
        builder.AddSystem(station.diagram)
        ctrls, loggers = _add_controllers(
            builder, station, spec,
            [(LIFT_OBJECTS[t.obj].radius, t.F_target, spec.force_noise_std, None) for t in part],
            pad_kinematics(station.bench), SIM_TIMING, "lift", Ti, scenario.log_period,
            offset=offset, hardware=False)
        bench = station.bench
        for k, (c, t) in enumerate(zip(bench.cells, part, strict=True)):
            o = LIFT_OBJECTS[t.obj]
            loggers[f"obj_{offset + k}"] = add_logger(
                builder, station.port(k, f"object_state.{o.name}"), f"obj_{offset + k}",
                scenario.log_period)
            loggers[f"F_n_{offset + k}"] = add_logger(
                builder, station.port(k, "true_normal_force"), f"F_n_{offset + k}",
                scenario.log_period)
            z_cols.append(_z_index(bench.plant, c.objects[o.name],
                                   bench.plant.GetBodyByName(o.name, c.objects[o.name])))
            if t.obj not in floors:
                floors[t.obj] = contact_force_floor(o.radius, bench.cells[0].readout)
        return AppDiagram(builder.Build(), station, controllers=ctrls,  # type: ignore[arg-type]
                          loggers=loggers, metrics=metrics, plot=plot,
                          extras={"bench": bench, "station": station, "trials": trials,
                                  "z_cols": z_cols, "timing": SIM_TIMING})

    app = batch(0)
    app.batches, app.build_batch = n_batches, batch
    return app


def _sim_station(scenario: Scenario, meshcat: Meshcat | None, spec: TactileSpec,
                 trials: list[LiftTrial], timing: TaskTiming, *,
                 seed_offset: int = 0) -> TactileStation:
    objs = [[(t.obj, lift_object_sdf(LIFT_OBJECTS[t.obj], t.true, object_mu_for(t.mu),
                                     spec.chain_links), None)] for t in trials]

    def place(plant, objects) -> None:
        for k, t in enumerate(trials):
            o = LIFT_OBJECTS[t.obj]
            inst = objects[k][o.name]
            plant.SetDefaultFloatingBaseBodyPose(plant.GetBodyByName(o.name, inst),
                                                 X_W_object(k))
            if not o.rigid:
                for sfx, q0, stiff, _c in chain_springs(t.true, spec.chain_links):
                    plant.AddForceElement(RevoluteSpring(
                        plant.GetJointByName(f"{o.name}_{sfx}", inst), q0, stiff))
            _add_supports(plant, k, o.radius)

    return make_tactile_station(scenario, meshcat, cells=SimCells(
        len(trials), objs, seed=spec.seed + seed_offset, noise_std=spec.noise_std,
        q_fingers0=[LIFT_OBJECTS[t.obj].radius + timing.open_margin for t in trials],
        pre_finalize=place, sensor_rate_hz=1.0 / CONTROL_PERIOD))


def _slip(data: dict[str, np.ndarray], k: int, z_col: int) -> tuple[np.ndarray, int | None]:
    """Object height relative to the pad [m] minus its value at the lift start; lift index."""
    phase = data[f"task_{k}"][:, LOG_COLUMNS.index("phase")]
    rel = data[f"obj_{k}"][:, z_col] - data[f"wrist_{k}"][:, 1]
    start = np.flatnonzero(phase == LIFT)
    if not start.size:
        return np.full_like(rel, np.nan), None
    i0 = int(start[0])
    return rel - rel[i0], i0


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval [%] of a binomial rate (n trials)."""
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (100.0 * max(0.0, c - h), 100.0 * min(1.0, c + h))


def _level_key(m: float) -> str:
    return "P_mean" if m == 0 else f"P_mean+{m * 100:g}%"


def _trial_row(data: dict[str, np.ndarray], k: int, t: LiftTrial, spec: TactileSpec,
               z_col: int, floor_N: float = math.nan) -> dict[str, Any]:
    log = data[f"task_{k}"]
    phase = log[:, LOG_COLUMNS.index("phase")]
    slip, i0 = _slip(data, k, z_col)
    finished = bool(phase[-1] in (HOLD, DONE))
    after = slip[i0:] if i0 is not None else np.array([np.nan])
    max_slip = float(np.nanmax(np.abs(after))) if np.any(np.isfinite(after)) else math.nan
    ok = finished and math.isfinite(max_slip) and max_slip < spec.slip_threshold
    held = np.isin(phase, (LIFT, CARRY, HOLD, DONE))
    F_ach = float(np.mean(data[f"F_n_{k}"][held, 0])) if np.any(held) else math.nan
    return {
        "object": t.obj, "radius_mm": LIFT_OBJECTS[t.obj].radius * 1e3, "margin": t.margin,
        "length_m": t.true.length, "mass_kg": t.mass, "mu": t.mu, "EI_Nm2": t.true.EI,
        "weight_N": weight_of(t.mass), "mass_nominal_kg": t.mass_nominal,
        "mu_nominal": t.mu_nominal,
        "F_min_eq121_true_N": t.F_min_true, "F_min_eq121_nominal_N": t.F_min_nominal,
        "F_target_N": t.F_target, "F_achieved_N": F_ach,
        "F_achieved_over_target": F_ach / t.F_target,
        "F_achieved_over_required": F_ach / t.F_min_true if t.F_min_true > 0 else math.nan,
        "target_meets_eq121": bool(t.F_target >= t.F_min_true),
        "eq121_satisfied": bool(F_ach >= t.F_min_true),
        "target_pressure_Pa": float(log[-1, LOG_COLUMNS.index("p_desired")]),
        "p_hold_over_target": (float(np.nanmean(log[held, LOG_COLUMNS.index("p_measured")]))
                               / float(log[-1, LOG_COLUMNS.index("p_desired")])
                               if np.any(held) else math.nan),
        "target_clipped": bool(log[-1, LOG_COLUMNS.index("target_clipped")] > 0.5),
        "hertz_fit_samples": int(log[-1, LOG_COLUMNS.index("fit_samples")]),
        "sensor_floor_N": floor_N,
        "target_below_sensor_floor": bool(t.F_target < floor_N),
        "max_slip_mm": max_slip * 1e3,
        "finished": finished, "failed": bool(phase[-1] == FAILED), "success": bool(ok),
    }


def lift_metrics(data: dict[str, np.ndarray], trials: list[LiftTrial], spec: TactileSpec,
                 z_cols: list[int], floors: dict[str, Any] | None = None) -> dict[str, Any]:
    """Per-trial outcome and the Table 1.3 layout, beside the thesis' rates; ``floors``:
    per object the Eq. 1.5 feature's floor (``sensor_floor.contact_force_floor``): trials
    whose target lies below it are flagged ``target_below_sensor_floor`` (the loop then
    regulates on noise-detected contact; its force is not the target's)."""
    floors = floors or {}
    rows = [_trial_row(data, k, t, spec, z_cols[k],
                       floors[t.obj].force_N if t.obj in floors else math.nan)
            for k, t in enumerate(trials)]
    table = []
    for name in dict.fromkeys(t.obj for t in trials):
        o = LIFT_OBJECTS[name]
        row: dict[str, Any] = {"object": name, "radius_mm": o.radius * 1e3,
                               "length_range_m": list(o.length_range)}
        for m in spec.force_margins:
            sel = [r for r in rows if r["object"] == name and r["margin"] == m]
            key = _level_key(m)
            n_ok = sum(r["success"] for r in sel)
            row[key] = 100.0 * n_ok / len(sel) if sel else math.nan
            row[f"{key}_trials"] = len(sel)
            row[f"{key}_ci95"] = list(wilson_interval(n_ok, len(sel)))
            row[f"{key}_ideal"] = (100.0 * sum(r["target_meets_eq121"] for r in sel) / len(sel)
                                   if sel else math.nan)
            ratio = [r["F_achieved_over_target"] for r in sel]
            row[f"{key}_F_achieved_over_target_mean"] = (float(np.nanmean(ratio)) if sel
                                                         else math.nan)
            row[f"{key}_F_achieved_over_target_range"] = (
                [float(np.nanmin(ratio)), float(np.nanmax(ratio))] if sel else [])
            row[f"{key}_targets_below_sensor_floor"] = sum(
                r["target_below_sensor_floor"] for r in sel)
            th = THESIS_TABLE_1_3.get(name)
            if th is not None and m in (0.0, 0.1):
                row[f"{key}_thesis"] = th[0] if m == 0 else th[1]
        table.append(row)
    finished = [r for r in rows if r["finished"]]
    below = sorted({r["object"] for r in rows if r["target_below_sensor_floor"]})
    return {"slip_threshold_mm": spec.slip_threshold * 1e3, "trials_per_level": spec.lift_trials,
            "sensor_floor": {n: f.as_dict() for n, f in floors.items()},
            "objects_with_targets_below_sensor_floor": below,
            "pressure_loop": spec.pressure_loop, "margin_basis": spec.margin_basis,
            "chain_links": spec.chain_links, "table_1_3": table, "trials": rows,
            "eq121_agreement": (sum(r["success"] == r["eq121_satisfied"] for r in finished)
                                / len(finished)) if finished else math.nan,
            "all_finished": len(finished) == len(rows)}


def plot_lift(path: Path, data: dict[str, np.ndarray], trials: list[LiftTrial],
              spec: TactileSpec, title: str, z_cols: list[int]) -> Path:
    """Slip and normal force per trial (main PNG) and the Table 1.3 bars (``_table.png``)."""
    import matplotlib.pyplot as plt

    t = data["time"]
    fig, ax = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for k, tr in enumerate(trials):
        slip, _ = _slip(data, k, z_cols[k])
        ls = "-" if tr.margin == 0 else "--"
        line, = ax[0].plot(t, slip * 1e3, ls, lw=1,
                           label=f"{tr.obj} +{tr.margin * 100:g}%" if k < 8 else None)
        ax[1].plot(t, data[f"F_n_{k}"][:, 0] / tr.F_min_true, ls, color=line.get_color(), lw=1)
    ax[0].axhline(-spec.slip_threshold * 1e3, color="r", ls=":", lw=1, label="slip threshold")
    ax[0].set_ylabel("object vs pad [mm]\n(from lift start)")
    ax[0].legend(fontsize=7, ncol=2)
    ax[1].axhline(1.0, color="k", ls=":", lw=1)
    ax[1].set_ylim(0, 3)
    ax[1].set_ylabel("F_n / (F_g / 2 mu)  (Eq. 1.21, true)")
    ax[1].set_xlabel("time [s]")
    fig.suptitle(f"{title}: grasp, lift, carry (solid P_mean, dashed +10 %)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    m = lift_metrics(data, trials, spec, z_cols)
    fig, ax = plt.subplots(figsize=(6, 3.2))
    keys = [_level_key(mg) for mg in spec.force_margins]
    w = 0.8 / len(keys)
    for j, key in enumerate(keys):
        x = np.arange(len(m["table_1_3"])) + j * w
        ax.bar(x, [r[key] for r in m["table_1_3"]], w, label=f"{key} (URA)")
        ax.plot(x, [r.get(f"{key}_thesis", np.nan) for r in m["table_1_3"]], "k_", ms=14,
                mew=2, label="thesis" if j == 0 else None)
    ax.set_xticks(np.arange(len(m["table_1_3"])) + w * (len(keys) - 1) / 2,
                  [r["object"] for r in m["table_1_3"]])
    ax.set_ylabel("success [%]")
    ax.set_title(f"Table 1.3 layout ({spec.lift_trials} trial(s) per level)", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(f"{path.with_suffix('')}_table.png", dpi=100)
    plt.close(fig)
    return path


__all__ = ["THESIS_TABLE_1_3", "LiftTrial", "build_grasp_and_lift_diagram", "lift_trials",
           "object_mu_for", "wilson_interval"]


