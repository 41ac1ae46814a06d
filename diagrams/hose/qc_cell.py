"""``hose_qc_cell``: the whole inspection workflow of Fig. 1.16 (Sec. 1.3.2), one state machine.

``hoses`` cells side by side, each a hose of a known inner diameter (cycling nominal,
undersized by 0.05 mm below the lower limit, oversized by 0.05 mm above the upper one) with
seeded lateral placement errors of the Go and No-Go units (uniform in a disc of
``placement_error_mm``), run by ``ura.systems.hose.workflow.WorkflowSupervisor`` on the reduced
cell plant + taxel board (``common.add_hose_cell``): pick from the collector, release on the
inclined support (slide to the stop), re-pick, spiral search + Go test, spiral search + No-Go
test, accept / reject bin, home.

``inject`` runs a failure path on every hose: ``spiral_exhausted`` (the Go unit's entrance
moved beyond the searched radius + D / 2; the searched radius must stay below the face's
half-size less that shift, or points fall beside the block into free air, where an insertion
reaches s_st without contact: a false FOUND that the search cannot tell from the bore),
``gonogo_ambiguous`` (the hose leaves the fingers 10 mm past the Go pin's tip: the indicator
has no contact), ``pick_failed`` (the collector is empty), and with ``cut_and_inspect`` (the
devices of ``ura.systems.hose`` at the workflow's ports, ``inspect.add_cut_and_inspect``, the
first of ``section_kinds`` under the microscope) ``cutter_fault`` (the blade stalls 4 mm into
its stroke) and ``focus_not_reached`` (a focus threshold T_f the images cannot reach).

Metrics: per hose the outcome (``workflow.OUTCOME_NAMES``), the final phase, the Go / No-Go
decisions, the spiral attempts, the hose's final place; counts per outcome; ``hung`` = hoses
still running at the end (must be 0); ``safe`` = every failed hose ended in the SAFE phase, out
of every block, at home.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.lcm import DrakeLcm
from pydrake.systems.framework import DiagramBuilder

from ura.systems.hose.cell import LOC_NAMES
from ura.systems.hose.gonogo import DECISION_NAMES, GoNoGoParams
from ura.systems.hose.spiral import SpiralParams
from ura.systems.hose.workflow import (
    OUTCOME_NAMES,
    PH,
    PHASES,
    WorkflowParams,
    WorkflowSupervisor,
    outcome_name,
)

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
from .search import placement_errors


def workflow_params(spec: Any, gonogo: bool | None = None,
                    cut_and_inspect: bool | None = None) -> WorkflowParams:
    """WorkflowParams of the settings (branches overridable)."""
    probe = probe_of(spec)
    sp = SpiralParams(0.010, spec.s_st_mm * 1e-3, spec.standoff_mm * 1e-3,
                      spec.search_radius_mm * 1e-3, probe)
    return WorkflowParams(gonogo=spec.gonogo if gonogo is None else gonogo,
                          cut_and_inspect=(spec.cut_and_inspect if cut_and_inspect is None
                                           else cut_and_inspect),
                          device_timeout=60.0,
                          spiral_D10=sp, spiral_cutter=sp,
                          test=GoNoGoParams(spec.s_t_mm * 1e-3, probe),
                          column_length=grasp_of(spec).column_length, period=probe.period)


def hose_diameters(spec: Any) -> list[tuple[str, float]]:
    """(class, inner diameter [m]) per hose (module docstring)."""
    n, t = spec.nominal_id_mm, spec.tolerance_mm
    kinds = (("nominal", n), ("undersize", n - t - 0.05), ("oversize", n + t + 0.05))
    return [(kinds[k % 3][0], kinds[k % 3][1] * 1e-3) for k in range(spec.hoses)]


def build_qc_cell_diagram(scenario: Scenario, meshcat: Meshcat | None = None,
                          hardware: bool = False, lcm: DrakeLcm | str | None = None, *,
                          hw: Any = None) -> AppDiagram:
    """The workflow per hose (module docstring)."""
    if hardware:
        raise ScenarioError(HW_MISSING.format("hose_qc_cell"))
    from ..scenario_hose import layout_of

    spec = spec_of(scenario)
    if spec.inject in ("cutter_fault", "focus_not_reached") and not spec.cut_and_inspect:
        raise ScenarioError(f"hose_qc_cell: app.inject {spec.inject!r} needs the "
                            "cut-and-inspect branch (app.cut_and_inspect: true)")
    nominal = layout_of(spec, *pins_of(spec))
    grasp, params = grasp_of(spec), workflow_params(spec)
    e = spec.placement_error_mm * 1e-3
    errs = placement_errors(spec.seed + 17, 2 * spec.hoses, e)
    builder = DiagramBuilder()
    hoses: list[dict[str, Any]] = []
    loggers = {}
    for k, (cls, d) in enumerate(hose_diameters(spec)):
        true = nominal.shifted("go_d10", [0.0, *errs[2 * k]])
        true = true.shifted("nogo_d10", [0.0, *errs[2 * k + 1]])
        kw: dict[str, Any] = {}
        if spec.inject == "spiral_exhausted":  # the entrance beyond the searched disc
            far = params.spiral_D10.max_radius + 0.5 * 0.010 + 1.0e-3
            true = true.shifted("go_d10", [0.0, far, 0.0] - np.r_[0.0, errs[2 * k]])
        elif spec.inject == "gonogo_ambiguous":
            kw["drop_depth"] = nominal.block("go_d10").thickness + 0.010
        elif spec.inject == "pick_failed":
            kw["hose_present"] = False
        rng = np.random.default_rng(spec.seed + 31 * k)
        off = np.array([0.0, *rng.uniform(-2e-3, 2e-3, 2)])  # tip in the first grasp
        cell = add_hose_cell(builder, f"hose{k}", true, hose_of(spec, d), grasp,
                             seed=spec.seed + k, noise_std=spec.noise_std,
                             tip_offset_collector=off, **kw)
        wf = builder.AddNamedSystem(f"hose{k}.workflow", WorkflowSupervisor(nominal, params))
        wire_controller(builder, cell, wf)
        if spec.cut_and_inspect:
            _cut_branch(builder, f"hose{k}", cell, wf, nominal, grasp.column_length, spec)
        p = scenario.log_period
        loggers[f"status_{k}"] = add_logger(builder, wf.GetOutputPort("status"),
                                            f"status_{k}", p)
        loggers[f"hose_{k}"] = add_logger(builder, cell.model.GetOutputPort("hose_state"),
                                          f"hose_{k}", p)
        loggers[f"tcp_{k}"] = add_logger(builder, cell.model.GetOutputPort("tcp_state"),
                                         f"tcp_{k}", p)
        hoses.append({"class": cls, "d": d})
    diagram = builder.Build()
    return AppDiagram(diagram, HoseCellStation(diagram), loggers=loggers,  # type: ignore[arg-type]
                      metrics=lambda data: qc_metrics(data, hoses, spec, nominal.home),
                      plot=lambda path, data, title: plot_qc(Path(path), data, hoses, title),
                      extras={"hoses": hoses})


def _cut_branch(builder: DiagramBuilder, name: str, cell: Any, wf: WorkflowSupervisor,
                layout: Any, column: float, spec: Any) -> None:
    """The devices at the workflow's cut-and-inspect ports (``inspect.add_cut_and_inspect``),
    with the injected device failure: a cutter that stalls mid-stroke, a focus threshold the
    images cannot reach."""
    from ura.systems.hose.microscope_control import AutofocusParams

    from .inspect import add_cut_and_inspect

    stall = 0.004 if spec.inject == "cutter_fault" else None
    af = (AutofocusParams(t_f=1.0e5, max_iterations=8) if spec.inject == "focus_not_reached"
          else None)
    add_cut_and_inspect(builder, name, cell, wf, layout, column, spec.section_kinds[0],
                        np.asarray(spec.focus_offset_mm) * 1e-3, stall_at=stall, autofocus=af)


def qc_metrics(data: dict[str, np.ndarray], hoses: list[dict[str, Any]], spec: Any,
               home: tuple[float, float, float]) -> dict[str, Any]:
    """Outcomes per hose and their counts (module docstring)."""
    if len(data["time"]) == 0:
        return {}
    per, counts = [], dict.fromkeys(OUTCOME_NAMES, 0)
    hung, safe = 0, True
    for k, h in enumerate(hoses):
        st, hs, tcp = data[f"status_{k}"][-1], data[f"hose_{k}"][-1], data[f"tcp_{k}"][-1]
        name = outcome_name(st[1])
        counts[name] += 1
        hung += int(name == "running")
        at_home = float(np.linalg.norm(tcp - np.asarray(home))) < 1e-3
        if name not in ("running", "accepted", "rejected"):
            safe = safe and int(st[0]) == PH["safe"] and at_home and int(hs[1]) < 0
        per.append({"class": h["class"], "inner_diameter_mm": round(h["d"] * 1e3, 4),
                    "outcome": name, "phase": PHASES[int(st[0])],
                    "go_test": DECISION_NAMES.get(int(st[2]), "?"),
                    "nogo_test": DECISION_NAMES.get(int(st[3]), "?"),
                    "spiral_attempts": int(st[4]), "hose_location": LOC_NAMES[int(hs[0])],
                    "tcp_at_home": at_home,
                    "done_time_s": _done_time(data, k)})
    return {"outcomes": {k: v for k, v in counts.items() if v}, "hung": hung,
            "safe": bool(safe), "inject": spec.inject or "none", "trials": len(hoses),
            "per_hose": per}


def _done_time(data: dict[str, np.ndarray], k: int) -> float:
    oc = data[f"status_{k}"][:, 1]
    i = np.flatnonzero(oc > 0)
    return float(data["time"][i[0]]) if i.size else math.nan


def plot_qc(path: Path, data: dict[str, np.ndarray], hoses: list[dict[str, Any]],
            title: str) -> Path:
    """Workflow phase vs time per hose, and the TCP path (top view) of the first hose."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(13, 5))
    t = data["time"]
    for k, h in enumerate(hoses):
        st = data[f"status_{k}"]
        ax[0].step(t, st[:, 0] + 0.08 * k, where="post",
                   label=f"hose {k} ({h['class']}): {outcome_name(st[-1, 1])}")
    ax[0].set_yticks(range(len(PHASES)), PHASES, fontsize=7)
    ax[0].set_xlabel("time [s]")
    ax[0].set_title("workflow phase (Fig. 1.16)")
    ax[0].legend(fontsize=7)
    for k in range(len(hoses)):
        tcp = data[f"tcp_{k}"]
        ax[1].plot(tcp[:, 0], tcp[:, 1], lw=1, label=f"hose {k}")
    ax[1].set_xlabel("x [m]")
    ax[1].set_ylabel("y [m]")
    ax[1].set_aspect("equal")
    ax[1].set_title("grip (TCP) path, top view")
    ax[1].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


__all__ = ["build_qc_cell_diagram", "hose_diameters", "qc_metrics", "workflow_params"]
