"""``hose_spiral_search``: the blind spiral search over seeded placement errors (Sec. 1.3.3,
Eq. 1.6-1.7, Fig. 1.21).

One cell per trial (``common.add_hose_cell``: reduced cell plant -> taxel board -> Eq. 1.3
centroid), ``trials`` per countersink diameter (``diameters_mm``, default 10 and 5 mm). Each
trial draws a lateral placement error uniform in a disc of radius ``placement_error_mm``
(seeded) and moves the true block by it; the controller
(``ura.systems.hose.spiral.SpiralSearchController``) knows only the nominal block frame and
searches the spiral of its D: at each point a short insertion, contact = the tactile indicator
C_I above C_It (0.04 mm), retract, next point; found = the centring validation depth s_st
(20 mm) reached. Once the search ends the gripper opens (the hose is handed over).

Metrics: attempts (points tried, the successful one included) per D: median / max / mean, the
found rate over all trials, the trials, per-trial errors and attempts, the thesis' figures
(12 attempts at D = 10 mm, up to 16 at D = 5 mm) and an upper bound beside them: the points
of a uniform spiral covering the error disc grown by D / 2, pi (e + D/2)^2 / (D/2)^2.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.lcm import DrakeLcm
from pydrake.systems.framework import DiagramBuilder

from ura.systems.hose.spiral import FOUND, SEARCH_NAMES, SpiralParams, SpiralSearchController

from ..app import AppDiagram, add_logger
from ..scenario import Scenario, ScenarioError
from .common import (
    HW_MISSING,
    HoseCellStation,
    add_hose_cell,
    grasp_of,
    hose_of,
    pins_of,
    probe_of,
    spec_of,
    wire_controller,
)

THESIS = {"attempts_D10": 12, "attempts_D5_max": 16}


def placement_errors(seed: int, n: int, radius: float) -> np.ndarray:
    """(n, 2) [m] lateral errors uniform in a disc of ``radius`` [m] (seeded)."""
    rng = np.random.default_rng(seed)
    r = radius * np.sqrt(rng.uniform(size=n))
    th = rng.uniform(0.0, 2.0 * math.pi, size=n)
    return np.stack([r * np.cos(th), r * np.sin(th)], axis=1)


def build_spiral_search_diagram(scenario: Scenario, meshcat: Meshcat | None = None,
                                hardware: bool = False, lcm: DrakeLcm | str | None = None, *,
                                hw: Any = None) -> AppDiagram:
    """Spiral-search trials side by side (module docstring)."""
    if hardware:
        raise ScenarioError(HW_MISSING.format("hose_spiral_search"))
    from ..scenario_hose import layout_of

    spec = spec_of(scenario)
    hose, grasp = hose_of(spec), grasp_of(spec)
    layout = layout_of(spec, *pins_of(spec))
    builder = DiagramBuilder()
    trials: list[dict[str, Any]] = []
    loggers = {}
    axis = np.array([1.0, 0.0, 0.0])
    for j, D_mm in enumerate(spec.diameters_mm):
        D = D_mm * 1e-3
        block = "search_d10" if D_mm >= 7.5 else "search_d5"
        errs = placement_errors(spec.seed + 1000 * j, spec.trials, spec.placement_error_mm * 1e-3)
        params = SpiralParams(D, spec.s_st_mm * 1e-3, spec.standoff_mm * 1e-3,
                              spec.search_radius_mm * 1e-3, probe_of(spec))
        hole = np.asarray(layout.block(block).origin) - axis * grasp.column_length
        for i, e in enumerate(errs):
            k = len(trials)
            true = layout.shifted(block, np.array([0.0, e[0], e[1]]))
            start = hole - axis * params.standoff
            cell = add_hose_cell(builder, f"trial{k}", true, hose, grasp, seed=spec.seed + k,
                                 noise_std=spec.noise_std, tcp0=start, start_held=True)
            ctrl = builder.AddNamedSystem(f"trial{k}.spiral", SpiralSearchController(
                params, hole, release_when_done=True))
            wire_controller(builder, cell, ctrl)
            period = scenario.log_period
            loggers[f"status_{k}"] = add_logger(builder, ctrl.GetOutputPort("status"),
                                                f"status_{k}", period)
            loggers[f"tcp_{k}"] = add_logger(builder, cell.model.GetOutputPort("tcp_state"),
                                             f"tcp_{k}", period)
            loggers[f"force_{k}"] = add_logger(builder, cell.model.GetOutputPort("axial_force"),
                                               f"force_{k}", period)
            trials.append({"D": D, "error": e, "hole": hole, "points": ctrl.points,
                           "index": i})
    diagram = builder.Build()
    station = HoseCellStation(diagram)
    return AppDiagram(diagram, station, loggers=loggers,  # type: ignore[arg-type]
                      metrics=lambda d: spiral_metrics(d, trials, spec),
                      plot=lambda path, d, title: plot_spiral(Path(path), d, trials, title),
                      extras={"trials": trials})


def _final(data: dict[str, np.ndarray], k: int) -> np.ndarray:
    return data[f"status_{k}"][-1]


def spiral_metrics(data: dict[str, np.ndarray], trials: list[dict[str, Any]],
                   spec: Any) -> dict[str, Any]:
    """Attempts per D, found rate (module docstring)."""
    if len(data["time"]) == 0:
        return {}
    out: dict[str, Any] = {}
    found_all, per = [], []
    for D_mm in spec.diameters_mm:
        att, found = [], []
        for k, t in enumerate(trials):
            if abs(t["D"] - D_mm * 1e-3) > 1e-9:
                continue
            st = _final(data, k)
            ok = int(st[0]) == FOUND
            found.append(ok)
            if ok:
                att.append(int(st[2]))
            per.append({"D_mm": D_mm, "error_mm": [round(float(v) * 1e3, 3) for v in t["error"]],
                        "outcome": SEARCH_NAMES.get(int(st[0]), "?"), "attempts": int(st[2])})
        key = f"D{D_mm:g}"
        a = np.asarray(att, float)
        out[f"attempts_{key}_median"] = float(np.median(a)) if a.size else math.nan
        out[f"attempts_{key}_max"] = int(a.max()) if a.size else 0
        out[f"attempts_{key}_mean"] = float(a.mean()) if a.size else math.nan
        out[f"found_rate_{key}"] = float(np.mean(found)) if found else 0.0
        e, r = spec.placement_error_mm, D_mm / 2
        out[f"attempts_bound_{key}"] = round(math.pi * (e + r) ** 2 / r**2, 1)
        found_all.extend(found)
    out["found_rate"] = float(np.mean(found_all)) if found_all else 0.0
    out["trials"] = len(trials)
    out["trials_per_D"] = spec.trials
    out["placement_error_mm"] = spec.placement_error_mm
    out["C_It_mm"], out["s_st_mm"] = spec.C_It_mm, spec.s_st_mm
    out["thesis"] = {"attempts_D10_example": THESIS["attempts_D10"],
                     "attempts_D5_max": THESIS["attempts_D5_max"]}
    out["per_trial"] = per
    return out


def plot_spiral(path: Path, data: dict[str, np.ndarray], trials: list[dict[str, Any]],
                title: str) -> Path:
    """Fig. 1.21-like: the explored path of the trial with the most attempts per D (lateral
    TCP offsets from the nominal hole, testing points, true entrance circle), the attempts
    histogram per D."""
    import matplotlib.pyplot as plt

    Ds = sorted({t["D"] for t in trials}, reverse=True)
    fig, ax = plt.subplots(2, len(Ds), figsize=(5 * len(Ds), 9), squeeze=False)
    for j, D in enumerate(Ds):
        ks = [k for k, t in enumerate(trials) if t["D"] == D]
        k = max(ks, key=lambda i: (int(_final(data, i)[0]) == FOUND, _final(data, i)[2]))
        t = trials[k]
        tcp = data[f"tcp_{k}"]
        force = data[f"force_{k}"][:, 0]
        rel = (tcp[:, 1:] - t["hole"][1:]) * 1e3
        a = ax[0, j]
        a.plot(t["points"][:, 0] * 1e3, t["points"][:, 1] * 1e3, ":", color="0.6",
               label="spiral points (Eq. 1.6-1.7)")
        a.plot(rel[:, 0], rel[:, 1], "-", color="C0", lw=1, label="TCP path")
        hit = force > 0.5
        a.plot(rel[hit, 0], rel[hit, 1], "x", color="C3", ms=5, label="face contact")
        circ = plt.Circle((t["error"][0] * 1e3, t["error"][1] * 1e3), D / 2 * 1e3, fill=False,
                          color="C2", lw=2, label="true countersink")
        a.add_patch(circ)
        st = _final(data, k)
        a.set_title(f"D = {D * 1e3:g} mm: {int(st[2])} attempts "
                    f"({'found' if int(st[0]) == FOUND else 'not found'})")
        a.set_aspect("equal")
        a.set_xlabel("y offset [mm]")
        a.set_ylabel("z offset [mm]")
        a.legend(fontsize=7, loc="upper right")
        att = [int(_final(data, i)[2]) for i in ks if int(_final(data, i)[0]) == FOUND]
        b = ax[1, j]
        if att:
            b.hist(att, bins=np.arange(0.5, max(att) + 1.5), color="C0")
        b.set_xlabel("attempts to find the countersink")
        b.set_ylabel("trials")
        b.set_title(f"D = {D * 1e3:g} mm, {len(ks)} seeded placement errors")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


__all__ = ["build_spiral_search_diagram", "placement_errors", "spiral_metrics"]
