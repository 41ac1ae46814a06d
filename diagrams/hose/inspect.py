"""The cut-and-inspect branch of the hose cell (thesis Sec. 1.3.4, Fig. 1.20, 1.23) and the
``hose_cut_and_inspect`` application.

:func:`add_cut_and_inspect` wires the devices of ``ura.systems.hose`` (the cutter and the
microscope, another module's) to the workflow's device ports
(``ura.systems.hose.workflow.WorkflowSupervisor``): the cutter (``cutter_cell.add_cutter``:
CutterSystem over the simulated board, behind its workflow adapter) answers ``cutter_command``
with ``cutter_status``; the simulated microscope (``microscope_cell.add_microscope_station``:
RgbdSensor + thin-lens blur on the hose-section model) sees the cell model's hose ``tip``; the
inspection loop (Algorithms 1 and 2 + sequencer, ``microscope_cell.add_inspection_loop``)
answers ``inspect_request`` with ``inspect_status`` and drives the arm through
``inspect_tcp``. The microscope's focus point is the hose tip at the workflow's microscope pose
moved by ``focus_offset`` [m] (cell frame): where the hose arrives is off focus and off centre,
as the thesis's initial blurred frame.

``hose_cut_and_inspect``: one hose per section kind (``section_kinds``: double lumen 1.6 mm,
single lumen 1.25 mm, single lumen with burrs), each through the workflow's cut-and-inspect
branch alone (pick, align, re-pick, spiral into the cutter's block, cut, microscope, bin).
Metrics per kind: outcome, centring / focus iterations, final F_c; the headline keys are those
of the double-lumen hose (Fig. 1.23a) and ``burr_case_detected`` (the burr hose rejected by
the inspection's defect, not accepted). The focus metric is labelled
(``microscope_sim.focus_metric_labels``): ``final_focus_metric_by_kind`` (double and single
lumen), ``final_focus_metric_calibrated_on`` (the simulated optics were tuned so the single
lumen lands just above T_f = 400, as it passes in the thesis's Fig. 1.23b) and the thesis's
F_c = 406.98 (``thesis_final_focus_metric``) only beside ``double_lumen_final_focus_metric``,
with a note: it is the thesis's double-lumen value and the simulation's (~ 575) is no
prediction of it.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.lcm import DrakeLcm
from pydrake.systems.framework import DiagramBuilder

from ura.systems.hose.cell import CellLayout
from ura.systems.hose.cutter import SimCutterBackend
from ura.systems.hose.cutter_cell import add_cutter
from ura.systems.hose.microscope_cell import (
    add_inspection_loop,
    add_microscope_station,
    microscope_frame,
)
from ura.systems.hose.microscope_control import AutofocusParams
from ura.systems.hose.microscope_sim import focus_metric_labels
from ura.systems.hose.workflow import WorkflowSupervisor, outcome_name

from ..app import AppDiagram, add_logger
from ..scenario import Scenario, ScenarioError
from .common import (
    HW_MISSING,
    CellHandles,
    HoseCellStation,
    add_hose_cell,
    grasp_of,
    hose_of,
    pins_of,
    spec_of,
    wire_controller,
)


def add_cut_and_inspect(builder: DiagramBuilder, name: str, cell: CellHandles,
                        wf: WorkflowSupervisor, layout: CellLayout, column: float, kind: str,
                        focus_offset: np.ndarray, *, stall_at: float | None = None,
                        autofocus: AutofocusParams | None = None) -> dict[str, Any]:
    """Cutter + microscope + inspection loop at ``wf``'s device ports (module docstring)."""
    _cut, ad = add_cutter(builder, SimCutterBackend(stall_at=stall_at), name=f"{name}.cutter")
    builder.Connect(wf.GetOutputPort("cutter_command"), ad.GetInputPort("cutter_command"))
    builder.Connect(ad.GetOutputPort("cutter_status"), wf.GetInputPort("cutter_status"))
    focus = np.asarray(layout.microscope) + [column, 0.0, 0.0] + np.asarray(focus_offset)
    X = microscope_frame(focus, (1.0, 0.0, 0.0))
    cam = add_microscope_station(builder, cell.model.GetOutputPort("tip"), kind, X,
                                 name=f"{name}.microscope")
    loop = add_inspection_loop(builder, cam.color_image_output_port(),
                               cell.model.GetOutputPort("tcp_state"),
                               wf.GetOutputPort("inspect_request"), X.rotation(),
                               autofocus=autofocus, name=f"{name}.inspect")
    builder.Connect(loop.inspect_status_output_port(), wf.GetInputPort("inspect_status"))
    builder.Connect(loop.inspect_tcp_output_port(), wf.GetInputPort("inspect_tcp"))
    return {"adapter": ad, "camera": cam, "loop": loop}


def build_cut_and_inspect_diagram(scenario: Scenario, meshcat: Meshcat | None = None,
                                  hardware: bool = False, lcm: DrakeLcm | str | None = None, *,
                                  hw: Any = None) -> AppDiagram:
    """One hose per section kind through the cut-and-inspect branch (module docstring)."""
    if hardware:
        raise ScenarioError(HW_MISSING.format("hose_cut_and_inspect"))
    from ..scenario_hose import layout_of
    from .qc_cell import workflow_params

    spec = spec_of(scenario)
    layout = layout_of(spec, *pins_of(spec))
    grasp = grasp_of(spec)
    params = workflow_params(spec, gonogo=False, cut_and_inspect=True)
    builder = DiagramBuilder()
    loggers = {}
    kinds = list(spec.section_kinds)
    for k, kind in enumerate(kinds):
        cell = add_hose_cell(builder, f"hose{k}", layout, hose_of(spec), grasp,
                             seed=spec.seed + k, noise_std=spec.noise_std)
        wf = builder.AddNamedSystem(f"hose{k}.workflow", WorkflowSupervisor(layout, params))
        wire_controller(builder, cell, wf)
        add_cut_and_inspect(builder, f"hose{k}", cell, wf, layout, grasp.column_length, kind,
                            np.asarray(spec.focus_offset_mm) * 1e-3)
        loggers[f"status_{k}"] = add_logger(builder, wf.GetOutputPort("status"), f"status_{k}",
                                            scenario.log_period)
    diagram = builder.Build()
    return AppDiagram(diagram, HoseCellStation(diagram), loggers=loggers,  # type: ignore[arg-type]
                      metrics=lambda data: inspect_metrics(data, kinds),
                      plot=lambda path, data, title: plot_inspect(Path(path), data, kinds,
                                                                  title))


def inspect_metrics(data: dict[str, np.ndarray], kinds: list[str]) -> dict[str, Any]:
    """Per kind: outcome, iterations, F_c; the headline keys (module docstring)."""
    if len(data["time"]) == 0:
        return {}
    per = {}
    for k, kind in enumerate(kinds):
        st = data[f"status_{k}"][-1]
        per[kind] = {"outcome": outcome_name(st[1]), "centring_iterations": int(st[5]),
                     "focus_iterations": int(st[6]), "final_focus_metric": float(st[7])}
    head = per.get("double", next(iter(per.values())))
    out: dict[str, Any] = {"centring_iterations": head["centring_iterations"],
                           "focus_iterations": head["focus_iterations"],
                           "final_focus_metric": head["final_focus_metric"]}
    # every clean kind's F_c, what the optics were calibrated on (the single lumen just above
    # T_f), the thesis's 406.98 only beside the double-lumen value, noted as no prediction
    out.update(focus_metric_labels({k: p["final_focus_metric"] for k, p in per.items()
                                    if k in ("double", "single")}))
    if "single_burr" in per:
        out["burr_case_detected"] = per["single_burr"]["outcome"] == "rejected"
    out["per_kind"] = per
    out["trials"] = len(kinds)
    return out


def plot_inspect(path: Path, data: dict[str, np.ndarray], kinds: list[str], title: str) -> Path:
    """Workflow phase and the reported focus metric vs time per section kind."""
    import matplotlib.pyplot as plt

    from ura.systems.hose.workflow import PHASES

    fig, ax = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    t = data["time"]
    for k, kind in enumerate(kinds):
        st = data[f"status_{k}"]
        ax[0].step(t, st[:, 0], where="post", label=f"{kind}: {outcome_name(st[-1, 1])}")
        fc = np.where(st[:, 7] > 0, st[:, 7], math.nan)
        ax[1].plot(t, fc, ".-", label=kind)
    ax[0].set_yticks(range(len(PHASES)), PHASES, fontsize=7)
    ax[0].legend(fontsize=8)
    ax[1].axhline(400.0, color="r", ls="--", label="T_f = 400")
    ax[1].set_ylabel("F_c (Eq. 1.16)")
    ax[1].set_xlabel("time [s]")
    ax[1].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


__all__ = ["add_cut_and_inspect", "build_cut_and_inspect_diagram", "inspect_metrics"]
