"""Grasp and lift with the minimum clamping force (thesis Sec. 1.4.4, Eq. 1.21, Table 1.3).

``build_grasp_and_lift_diagram``: one bench cell per trial. Each trial is an object of Table 1.3
(``objects``: cables R = 1, 2, 3 mm, aluminium tube; ``systems.tactile.objects``) lying free on
two supports between the open fingers, with a seeded mass (lumped mass of the mid-range length
times 1 +- ``mass_spread``) and a seeded silicone-object friction coefficient (nominal times
1 +- ``mu_spread``). The controller (:class:`~ura.diagrams.tactile_alignment.TactileTaskController`,
``task="lift"``) re-executes the pipeline per trial as in the thesis: probing close, closed-form
Hertz fit + sixth-order regressor; target force per finger from Eq. 1.21 with the *nominal*
weight and friction, F_n = F_g / (2 mu) (1 + margin); target pressure = Hertz tactile pressure of
that force; close with feedforward + feedback on the tactile pressure (Fig. 1.25); lift by
``lift_height`` and carry along the cable by ``carry_distance`` slowly (raised-cosine profiles,
peak acceleration ~3 % of g), hold.

Success: the object's displacement relative to the pad between the start of the lift and the
end stays below ``slip_threshold`` (default 1 mm; a dropped object falls > 10 mm). Force levels
``force_margins``: 0 -> "P_mean" (the Eq. 1.21 minimum of the mean object), 0.1 -> "P_mean + 10 %"
(the thesis' 10 % increase of the clamping force). Metrics: per trial the true weight, mu,
the Eq. 1.21 minimum of the *true* object, target and achieved normal force, slip, success;
the Table 1.3 layout ``table`` (object, radius, length range, success rate per level).

The per-trial spreads are simulation choices (the thesis does not give them): they stand for
the unknown hanging length and surface state of the real objects; with +- 3 % each the worst
true requirement is 6 % above the nominal one, so the P_mean + 10 % level should hold while
P_mean fails for trials drawn heavier / more slippery than nominal. Default: one trial per
object and level (8 cells, 2.3 s simulated at a 2 ms plant step); raise ``lift_trials`` for rates.

Friction: Drake combines the pad's mu (``models.hande.PAD_MU``) and the object's as
2 mu_p mu_o / (mu_p + mu_o); the object SDF gets the mu_o that makes the combined coefficient
the trial's mu (the silicone-object coefficient of Eq. 1.21).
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
from pydrake.systems.framework import DiagramBuilder

from ura.models.hande import PAD_MU
from ura.systems.tactile import minimum_clamping_force, weight_of
from ura.systems.tactile.objects import OBJECTS, object_sdf

from .app import AppDiagram, add_logger
from .scenario import Scenario, ScenarioError
from .scenario_tactile import TactileSpec
from .tactile import _spec, _wrist_feedforward
from .tactile_alignment import (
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
from .tactile_bench import X_W_object, build_bench, cell_origin

SUPPORT_X = 0.022  # [m] support blocks under the object's ends, outside the fingers (+-12.5 mm)


@dataclass(frozen=True)
class LiftTrial:
    """One seeded trial: object name, force margin, true mass [kg] and mu, nominal ones."""

    obj: str
    margin: float
    mass: float
    mu: float
    mass_nominal: float
    mu_nominal: float

    @property
    def F_min_nominal(self) -> float:
        """[N] Eq. 1.21 of the nominal object."""
        return float(minimum_clamping_force(weight_of(self.mass_nominal), self.mu_nominal))

    @property
    def F_target(self) -> float:
        """[N] per finger: Eq. 1.21 nominal times (1 + margin)."""
        return float(minimum_clamping_force(weight_of(self.mass_nominal), self.mu_nominal,
                                            self.margin))

    @property
    def F_min_true(self) -> float:
        """[N] Eq. 1.21 of the true (drawn) object."""
        return float(minimum_clamping_force(weight_of(self.mass), self.mu))


def lift_trials(spec: TactileSpec) -> list[LiftTrial]:
    """Seeded trials: for each object, ``lift_trials`` draws (mass, mu), each run at every
    force margin (paired: the same objects at both levels)."""
    rng = np.random.default_rng(spec.seed)
    out = []
    for name in spec.objects:
        if name not in OBJECTS:
            raise ScenarioError(f"grasp_and_lift: unknown object {name!r}; known: "
                                f"{sorted(OBJECTS)}")
        obj = OBJECTS[name]
        for _ in range(spec.lift_trials):
            fm = 1 + spec.mass_spread * rng.uniform(-1, 1)
            fmu = 1 + spec.mu_spread * rng.uniform(-1, 1)
            for margin in spec.force_margins:
                out.append(LiftTrial(name, float(margin), obj.mass() * fm, obj.mu * fmu,
                                     obj.mass(), obj.mu))
    return out


def object_mu_for(mu_combined: float, mu_pad: float = PAD_MU) -> float:
    """mu_o with 2 mu_p mu_o / (mu_p + mu_o) = mu_combined (Drake's friction combination)."""
    if not 0 < mu_combined < 2 * mu_pad:
        raise ValueError(f"combined mu {mu_combined!r} not reachable with pad mu {mu_pad!r}")
    return mu_combined * mu_pad / (2 * mu_pad - mu_combined)


def build_grasp_and_lift_diagram(scenario: Scenario, meshcat: Meshcat | None = None,
                                 hardware: bool = False,
                                 lcm: DrakeLcm | str | None = None) -> AppDiagram:
    """Grasp-and-lift trials (module docstring). The hardware gripper loop needs the two
    serial ports and a calibration table: ``tactile_hardware.run_tactile_hardware``."""
    if hardware:
        raise ScenarioError("grasp_and_lift on hardware: use ura.diagrams.tactile_hardware."
                            "run_tactile_hardware(scenario, tactile_port, gripper_port, "
                            "calibration=...) (CLI: ura hw grasp_and_lift --tactile-port P "
                            "--gripper-port Q --calibration TABLE); there is no arm, so the "
                            "lift is a hold with a slip watch")
    spec = _spec(scenario)
    trials = lift_trials(spec)
    if not trials:
        raise ScenarioError("grasp_and_lift: no trials (objects / lift_trials / force_margins)")
    if any(m < 0 for m in spec.force_margins) or not spec.slip_threshold > 0:
        raise ScenarioError("grasp_and_lift: force_margins must be >= 0, slip_threshold > 0")
    builder = DiagramBuilder()
    objs = []
    for t in trials:
        o = OBJECTS[t.obj]
        objs.append([(o.name, object_sdf(o, mass=t.mass, mu=object_mu_for(t.mu)), None)])

    def place(plant, objects) -> None:
        for k, t in enumerate(trials):
            o = OBJECTS[t.obj]
            body = plant.GetBodyByName(o.name, objects[k][o.name])
            plant.SetDefaultFloatingBaseBodyPose(body, X_W_object(k))
            props = ProximityProperties()
            AddContactMaterial(friction=CoulombFriction(0.3, 0.3), properties=props)
            top = cell_origin(k)[2] - o.radius
            for side in (-1, 1):
                X = RigidTransform(cell_origin(k) * [1, 1, 0]
                                   + [side * SUPPORT_X, 0.0, top - 0.005])
                plant.RegisterCollisionGeometry(plant.world_body(), X, Box(0.008, 0.02, 0.01),
                                                f"support_{k}_{side}", props)
                plant.RegisterVisualGeometry(plant.world_body(), X, Box(0.008, 0.02, 0.01),
                                             f"support_{k}_{side}",
                                             np.array([0.6, 0.5, 0.4, 1.0]))

    timing = TaskTiming(lift=0.5, carry=0.5)
    bench = build_bench(builder, scenario, len(trials), objs, meshcat=meshcat, seed=spec.seed,
                        noise_std=spec.noise_std,
                        q_fingers0=[OBJECTS[t.obj].radius + timing.open_margin
                                    for t in trials],
                        pre_finalize=place, sensor_rate_hz=1.0 / CONTROL_PERIOD)
    _wrist_feedforward(builder, bench)
    R_WP0, h, L = pad_kinematics(bench)
    period = scenario.log_period
    loggers = {}
    ctrls = {}
    for k, t in enumerate(trials):
        ctrl = builder.AddNamedSystem(f"cell{k}.grasp", TactileTaskController(
            OBJECTS[t.obj].radius, t.F_target, max_indentation=spec.lift_max_indentation,
            R_WP0=R_WP0, h=h, pad_length=L, task="lift", timing=timing,
            lift_height=spec.lift_height, carry_distance=spec.carry_distance,
            force_noise_std=spec.force_noise_std, integral_time=spec.integral_time,
            seed=spec.seed + k))
        connect_controller(builder, bench, k, ctrl)
        ctrls[f"cell{k}"] = ctrl
        cell = bench.cells[k]
        loggers[f"task_{k}"] = add_logger(builder, ctrl.GetOutputPort("task_log"),
                                          f"task_{k}", period)
        loggers[f"obj_{k}"] = add_logger(builder, bench.plant.get_state_output_port(
            cell.objects[OBJECTS[t.obj].name]), f"obj_{k}", period)
        loggers[f"wrist_{k}"] = add_logger(builder, bench.plant.get_state_output_port(
            cell.wrist), f"wrist_{k}", period)
        loggers[f"F_n_{k}"] = add_logger(builder, cell.sampler.GetOutputPort("normal_force"),
                                         f"F_n_{k}", period)
    diagram = builder.Build()

    def metrics(data: dict[str, np.ndarray]) -> dict[str, Any]:
        if len(data["time"]) == 0:
            return {}
        return lift_metrics(data, trials, spec)

    def plot(path: Path, data: dict[str, np.ndarray], title: str) -> Path:
        return plot_lift(Path(path), data, trials, spec, title)

    return AppDiagram(diagram, bench, controllers=ctrls, loggers=loggers,  # type: ignore[arg-type]
                      metrics=metrics, plot=plot, extras={"bench": bench, "trials": trials})


def _slip(data: dict[str, np.ndarray], k: int) -> tuple[np.ndarray, int | None]:
    """Object height relative to the pad [m] minus its value at the lift start; lift index."""
    phase = data[f"task_{k}"][:, LOG_COLUMNS.index("phase")]
    rel = data[f"obj_{k}"][:, 6] - data[f"wrist_{k}"][:, 1]
    start = np.flatnonzero(phase == LIFT)
    if not start.size:
        return np.full_like(rel, np.nan), None
    i0 = int(start[0])
    return rel - rel[i0], i0


def lift_metrics(data: dict[str, np.ndarray], trials: list[LiftTrial],
                 spec: TactileSpec) -> dict[str, Any]:
    """Per-trial outcome and the Table 1.3 layout."""
    rows = []
    for k, t in enumerate(trials):
        log = data[f"task_{k}"]
        phase = log[:, LOG_COLUMNS.index("phase")]
        slip, i0 = _slip(data, k)
        finished = bool(phase[-1] in (HOLD, DONE))
        after = slip[i0:] if i0 is not None else np.array([np.nan])
        max_slip = float(np.nanmax(np.abs(after))) if np.any(np.isfinite(after)) else math.nan
        ok = finished and math.isfinite(max_slip) and max_slip < spec.slip_threshold
        held = (np.isin(phase, (LIFT, CARRY, HOLD, DONE)))
        F_ach = float(np.mean(data[f"F_n_{k}"][held, 0])) if np.any(held) else math.nan
        p_d = float(log[-1, LOG_COLUMNS.index("p_desired")])
        rows.append({
            "object": t.obj, "radius_mm": OBJECTS[t.obj].radius * 1e3, "margin": t.margin,
            "mass_kg": t.mass, "mu": t.mu, "weight_N": weight_of(t.mass),
            "F_min_eq121_true_N": t.F_min_true, "F_min_eq121_nominal_N": t.F_min_nominal,
            "F_target_N": t.F_target, "F_achieved_N": F_ach,
            "F_achieved_over_required": F_ach / t.F_min_true if t.F_min_true > 0 else math.nan,
            "eq121_satisfied": bool(F_ach >= t.F_min_true),
            "target_pressure_Pa": p_d, "max_slip_mm": max_slip * 1e3,
            "finished": finished, "failed": bool(phase[-1] == FAILED), "success": bool(ok),
        })
    table = []
    for name in dict.fromkeys(t.obj for t in trials):
        o = OBJECTS[name]
        row: dict[str, Any] = {"object": name, "radius_mm": o.radius * 1e3,
                               "length_range_m": list(o.length_range)}
        for m in spec.force_margins:
            sel = [r for r in rows if r["object"] == name and r["margin"] == m]
            key = "P_mean" if m == 0 else f"P_mean+{m * 100:g}%"
            row[key] = 100.0 * sum(r["success"] for r in sel) / len(sel) if sel else math.nan
        table.append(row)
    return {"slip_threshold_mm": spec.slip_threshold * 1e3, "trials_per_level": spec.lift_trials,
            "mass_spread": spec.mass_spread, "mu_spread": spec.mu_spread,
            "table_1_3": table, "trials": rows,
            "eq121_consistent": all(r["success"] == r["eq121_satisfied"] for r in rows
                                    if r["finished"])}


def plot_lift(path: Path, data: dict[str, np.ndarray], trials: list[LiftTrial],
              spec: TactileSpec, title: str) -> Path:
    """Slip and normal force per trial (main PNG) and the Table 1.3 bars (``_table.png``)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = data["time"]
    fig, ax = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for k, tr in enumerate(trials):
        slip, _ = _slip(data, k)
        ls = "-" if tr.margin == 0 else "--"
        line, = ax[0].plot(t, slip * 1e3, ls, lw=1, label=f"{tr.obj} +{tr.margin * 100:g}%")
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
    m = lift_metrics(data, trials, spec)
    fig, ax = plt.subplots(figsize=(6, 3.2))
    keys = [k for k in m["table_1_3"][0] if k.startswith("P_mean")]
    w = 0.8 / len(keys)
    for j, key in enumerate(keys):
        ax.bar(np.arange(len(m["table_1_3"])) + j * w, [r[key] for r in m["table_1_3"]], w,
               label=key)
    ax.set_xticks(np.arange(len(m["table_1_3"])) + w * (len(keys) - 1) / 2,
                  [r["object"] for r in m["table_1_3"]])
    ax.set_ylabel("success [%]")
    ax.set_title(f"Table 1.3 layout ({spec.lift_trials} trial(s) per level)", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(f"{path.with_suffix('')}_table.png", dpi=100)
    plt.close(fig)
    return path


__all__ = ["LiftTrial", "build_grasp_and_lift_diagram", "lift_trials", "object_mu_for"]


