"""Cut-and-inspect in simulation: the hose section under the simulated microscope, Algorithms
1 and 2 closing the loop, the burr check, and a Fig. 1.23-like frame sequence.

:func:`run_cut_and_inspect_sim` builds one Diagram: a SceneGraph with the hose section model
(``models/hose/``) on a frame H and the simulated microscope (camera frame C = world, looking
along +z); :class:`MicroscopeCentring` and :class:`MicroscopeAutofocus` read the blurred frames;
:class:`CutInspectSequencer` enables centring, then focus, then inspects the focused frame
(:func:`ura.systems.hose.vision.inspect_section`); :class:`IdealArmHosePose` places the hose at
its initial pose in C translated by the sum of the two ``p_C`` corrections.

Stated simplification (for this entry point only): the arm is ideal, it realises each correction
within one period. The cell application replaces :class:`IdealArmHosePose` with the UR5e station
tracking the same ``p_C`` set points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    FramePoseVector,
    GeometryFrame,
    GeometryInstance,
    Mesh,
    PerceptionProperties,
    RenderLabel,
    Rgba,
    SceneGraph,
)
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Context, DiagramBuilder, LeafSystem, State
from pydrake.systems.primitives import Adder
from pydrake.systems.sensors import ImageRgba8U

from .microscope import MicroscopeOptics, add_simulated_microscope
from .microscope_control import (
    CONVERGED,
    FAILED,
    IDLE,
    ITERATING,
    AutofocusParams,
    CentringParams,
    MicroscopeAutofocus,
    MicroscopeCentring,
)
from .microscope_models import HOSE_RGBA, model_paths
from .vision import SectionQuality, focus_measure, inspect_section, rgb_threshold_mask

PHASES = ("centring", "focus", "inspect", "done")


class IdealArmHosePose(LeafSystem):
    """The hose section's pose for SceneGraph: X_CH = translation(p0_C + p_C), X_WC = I.

    Input ``p_C`` (3,) [m] correction; output ``geometry_pose`` (FramePoseVector).
    Registers the section mesh (perception role, hose blue) on its frame H at construction.
    """

    def __init__(self, scene_graph: SceneGraph, kind: str, p0_C: np.ndarray) -> None:
        super().__init__()
        self._p0 = np.asarray(p0_C, float).reshape(3)
        self._src = scene_graph.RegisterSource(f"hose_section_{kind}")
        self._frame = scene_graph.RegisterFrame(self._src, GeometryFrame("hose_section"))
        _, obj = model_paths(kind)
        gid = scene_graph.RegisterGeometry(self._src, self._frame, GeometryInstance(
            RigidTransform(), Mesh(str(obj)), "hose_section"))
        props = PerceptionProperties()
        props.AddProperty("phong", "diffuse", Rgba(*HOSE_RGBA))
        props.AddProperty("label", "id", RenderLabel(1))
        scene_graph.AssignRole(self._src, gid, props)
        self._p = self.DeclareVectorInputPort("p_C", 3)
        self.DeclareAbstractOutputPort("geometry_pose", lambda: AbstractValue.Make(
            FramePoseVector()), self._pose)

    @property
    def source_id(self):  # -> SourceId
        return self._src

    def _pose(self, context: Context, out: AbstractValue) -> None:
        p = self._p0 + np.asarray(self._p.Eval(context), float)
        poses = FramePoseVector()
        poses.set_value(self._frame, RigidTransform(p))
        out.set_value(poses)


@dataclass
class _SeqState:
    phase: int = 0
    status: int = ITERATING
    reason: str = ""
    quality: SectionQuality | None = None
    frames: tuple = ()  # (t, phase, rgb) per tick


class CutInspectSequencer(LeafSystem):
    """Centring -> focus -> inspect (module docstring). One tick per ``period`` [s].

    Inputs: ``centring_status``, ``focus_status`` (1,) (microscope_control codes),
    ``color_image``; optional (unconnected: as noted) ``request`` (1,) (> 0.5 starts an
    inspection, <= 0.5 resets to idle for the next hose; unconnected: start at once),
    ``centring_iterations``, ``focus_iterations``, ``focus_metric`` (1,) (the loops' outputs, for
    ``inspect_status``; unconnected: 0, 0, NaN).
    Outputs: ``enable_centring``, ``enable_focus`` (1,) (1 run, 0 hold, -1 reset while idle);
    ``status`` (1,) (IDLE / ITERATING /
    CONVERGED = inspected clean / FAILED, the reason in the state); ``inspect_status`` (4,) =
    [the workflow's inspection state (0 idle, 1 running, 2 ok, 3 focus failed / not
    inspectable, 4 defect), centring iterations, focus iterations, F_c].
    State: abstract (phase, status, reason, the section quality, the frames seen, for Fig. 1.23).
    """

    def __init__(self, period: float = 0.5, width: int = 640, height: int = 480,
                 record_frames: bool = True) -> None:
        super().__init__()
        self._record = record_frames
        self._cs = self.DeclareVectorInputPort("centring_status", 1)
        self._fs = self.DeclareVectorInputPort("focus_status", 1)
        self._img = self.DeclareAbstractInputPort("color_image", AbstractValue.Make(
            ImageRgba8U(width, height)))
        self._req = self.DeclareVectorInputPort("request", 1)
        self._ci = self.DeclareVectorInputPort("centring_iterations", 1)
        self._fi = self.DeclareVectorInputPort("focus_iterations", 1)
        self._fm = self.DeclareVectorInputPort("focus_metric", 1)
        self.DeclareAbstractState(AbstractValue.Make(_SeqState()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(float(period), 0.0, self._tick)
        dep = {self.all_state_ticket()}

        def enable(phase: int):
            def calc(c: Context, o) -> None:
                s = self.seq_state(c)
                if s.status == IDLE:
                    o.SetFromVector([-1.0])  # reset the loops: no inspection under way
                else:
                    o.SetFromVector([1.0 if s.phase == phase and s.status == ITERATING
                                     else 0.0])
            return calc

        self.DeclareVectorOutputPort("enable_centring", 1, enable(0), prerequisites_of_calc=dep)
        self.DeclareVectorOutputPort("enable_focus", 1, enable(1), prerequisites_of_calc=dep)
        self.DeclareVectorOutputPort("status", 1, lambda c, o: o.SetFromVector(
            [float(self.seq_state(c).status)]), prerequisites_of_calc=dep)
        self.DeclareVectorOutputPort("inspect_status", 4, self._inspect_status)

    def seq_state(self, context: Context) -> _SeqState:
        return context.get_abstract_state(0).get_value()

    def _opt(self, port, context: Context, default: float) -> float:
        return float(port.Eval(context)[0]) if port.HasValue(context) else default

    def _inspect_status(self, context: Context, out) -> None:
        s = self.seq_state(context)
        code = {IDLE: 0, ITERATING: 1, CONVERGED: 2}.get(s.status)
        if code is None:
            code = 4 if s.quality is not None and s.quality.burr else 3
        out.SetFromVector([float(code), self._opt(self._ci, context, 0.0),
                           self._opt(self._fi, context, 0.0),
                           self._opt(self._fm, context, math.nan)])

    def _tick(self, context: Context, state: State) -> None:
        old = self.seq_state(context)
        s = _SeqState(old.phase, old.status, old.reason, old.quality, old.frames)
        requested = self._opt(self._req, context, 1.0) > 0.5
        if not requested:
            state.get_mutable_abstract_state(0).set_value(_SeqState(status=IDLE))
            return
        if s.status == IDLE:
            s = _SeqState()
        if s.status != ITERATING:
            state.get_mutable_abstract_state(0).set_value(s)
            return
        rgb = np.array(self._img.Eval(context).data[:, :, :3], copy=True)
        if self._record:
            s.frames = (*s.frames, (context.get_time(), s.phase, rgb))
        code = {0: self._cs, 1: self._fs}.get(s.phase)
        st = int(code.Eval(context)[0]) if code is not None else CONVERGED
        if s.phase in (0, 1) and st == FAILED:
            s.status, s.reason = FAILED, f"{PHASES[s.phase]} failed"
        elif s.phase in (0, 1) and st == CONVERGED:
            s.phase += 1
        elif s.phase == 2:
            s.quality = inspect_section(rgb_threshold_mask(rgb))
            s.status = CONVERGED if s.quality.passed else FAILED
            s.reason = s.quality.reason
            s.phase = 3
        state.get_mutable_abstract_state(0).set_value(s)


@dataclass
class InspectionResult:
    """Outcome of :func:`run_cut_and_inspect_sim` (counts are robot moves; F on 0-255 grey)."""

    kind: str
    status: str  # "passed" | "failed"
    reason: str
    centring_iterations: int
    focus_iterations: int
    final_focus_metric: float
    final_centring_px: float
    focus_history: tuple[float, ...]
    centring_history: tuple[float, ...]
    quality: SectionQuality | None
    sim_time: float
    frames: tuple = field(default=(), repr=False)

    def summary(self) -> dict:
        """JSON-ready numbers (no frames)."""
        q = self.quality
        return {"kind": self.kind, "status": self.status, "reason": self.reason,
                "centring_iterations": self.centring_iterations,
                "focus_iterations": self.focus_iterations,
                "final_focus_metric": round(self.final_focus_metric, 2),
                "final_centring_px": round(self.final_centring_px, 2),
                "burr_detected": bool(q.burr) if q is not None else None,
                "section_excess": round(q.excess, 4) if q is not None else None,
                "centroid_offset_px": round(q.offset_px, 2) if q is not None else None}


def run_cut_and_inspect_sim(kind: str = "double",
                            offset_C: tuple[float, float, float] = (6e-4, -4e-4, 0.027),
                            optics: MicroscopeOptics | None = None,
                            centring: CentringParams | None = None,
                            autofocus: AutofocusParams | None = None,
                            t_max: float = 60.0, record_frames: bool = True
                            ) -> InspectionResult:
    """Centre, focus and inspect one section (module docstring).

    Args:
        kind: "single", "double" or "single_burr" (microscope_models.KINDS).
        offset_C: [m] initial hose-face offset from the focused, centred pose in C (x right,
            y down, z away from the camera: + is beyond the focus, where Algorithm 2 starts).
        t_max: [s] simulated time limit (the loops' own iteration limits end them earlier).
    """
    optics = MicroscopeOptics() if optics is None else optics
    centring = CentringParams() if centring is None else centring
    autofocus = AutofocusParams() if autofocus is None else autofocus
    period = centring.period
    b = DiagramBuilder()
    sg = b.AddSystem(SceneGraph())
    p0 = np.array([offset_C[0], offset_C[1], optics.s_focus + offset_C[2]])
    arm = b.AddNamedSystem("ideal_arm", IdealArmHosePose(sg, kind, p0))
    b.Connect(arm.GetOutputPort("geometry_pose"), sg.get_source_pose_port(arm.source_id))
    cam = add_simulated_microscope(b, sg, RigidTransform(), optics)
    w, h = optics.width, optics.height
    cen = b.AddNamedSystem("centring", MicroscopeCentring(centring, w, h))
    foc = b.AddNamedSystem("autofocus", MicroscopeAutofocus(autofocus, w, h))
    seq = b.AddNamedSystem("sequencer", CutInspectSequencer(period, w, h, record_frames))
    add = b.AddSystem(Adder(2, 3))
    img = cam.color_image_output_port()
    for sysm in (cen, foc, seq):
        b.Connect(img, sysm.GetInputPort("color_image"))
    b.Connect(seq.GetOutputPort("enable_centring"), cen.GetInputPort("enable"))
    b.Connect(seq.GetOutputPort("enable_focus"), foc.GetInputPort("enable"))
    b.Connect(cen.GetOutputPort("status"), seq.GetInputPort("centring_status"))
    b.Connect(foc.GetOutputPort("status"), seq.GetInputPort("focus_status"))
    b.Connect(cen.GetOutputPort("p_C"), add.get_input_port(0))
    b.Connect(foc.GetOutputPort("p_C"), add.get_input_port(1))
    b.Connect(add.get_output_port(), arm.GetInputPort("p_C"))
    diagram = b.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    sim.Initialize()
    seq_ctx = seq.GetMyContextFromRoot(ctx)
    t = 0.0
    while t < t_max and seq.seq_state(seq_ctx).status == ITERATING:
        t += period
        sim.AdvanceTo(t + 1e-9)
    s = seq.seq_state(seq_ctx)
    cs = cen.loop_state(cen.GetMyContextFromRoot(ctx))
    fs = foc.loop_state(foc.GetMyContextFromRoot(ctx))
    reason = s.reason
    if s.status == FAILED and s.phase in (0, 1):
        reason = (cs if s.phase == 0 else fs).reason
    elif s.status == ITERATING:
        reason = f"time limit {t_max:g} s reached in phase {PHASES[s.phase]}"
    f_final = fs.history[-1] if fs.history else math.nan
    return InspectionResult(kind, "passed" if s.status == CONVERGED else "failed", reason,
                            cs.iteration, fs.iteration, float(f_final),
                            float(cs.history[-1]) if cs.history else math.nan,
                            fs.history, cs.history, s.quality, t, s.frames)


def focus_curve(kind: str, dz: list[float] | np.ndarray, optics: MicroscopeOptics | None = None
                ) -> np.ndarray:
    """F (Eq. 1.16) of the centred section at focus offsets dz [m] (+: beyond the focus); (N,)."""
    optics = MicroscopeOptics() if optics is None else optics
    b = DiagramBuilder()
    sg = b.AddSystem(SceneGraph())
    arm = b.AddSystem(IdealArmHosePose(sg, kind, np.array([0.0, 0.0, optics.s_focus])))
    b.Connect(arm.GetOutputPort("geometry_pose"), sg.get_source_pose_port(arm.source_id))
    cam = add_simulated_microscope(b, sg, RigidTransform(), optics)
    b.ExportOutput(cam.color_image_output_port(), "color_image")
    diagram = b.Build()
    ctx = diagram.CreateDefaultContext()
    arm_ctx = arm.GetMyContextFromRoot(ctx)
    out = []
    for z in np.asarray(dz, float):
        arm.GetInputPort("p_C").FixValue(arm_ctx, [0.0, 0.0, float(z)])
        rgb = np.asarray(diagram.GetOutputPort("color_image").Eval(ctx).data)[:, :, :3]
        out.append(focus_measure(rgb))
    return np.array(out)


#: what the simulated optics' F scale was calibrated on (see :mod:`.microscope`)
FOCUS_CALIBRATED_ON = ("single lumen just above T_f (in focus F ~ 405-420 > 400, as the "
                       "thesis's single-lumen samples pass, Fig. 1.23b)")
THESIS_DOUBLE_LUMEN_F_C = 406.98  # Fig. 1.23a: the double-lumen hose's final F_c


def focus_metric_labels(final_by_kind: dict[str, float]) -> dict:
    """The labelled focus-metric keys of a JSON result from each kind's final F_c (Eq. 1.16).

    ``final_focus_metric_by_kind`` (rounded), ``final_focus_metric_calibrated_on``; where the
    double lumen ran, ``thesis_final_focus_metric`` (406.98) beside its value with a note.
    """
    out: dict = {"final_focus_metric_by_kind": {k: round(float(v), 2)
                                                for k, v in final_by_kind.items()},
                 "final_focus_metric_calibrated_on": FOCUS_CALIBRATED_ON}
    if "double" in final_by_kind:
        out["double_lumen_final_focus_metric"] = round(float(final_by_kind["double"]), 2)
        out["thesis_final_focus_metric"] = THESIS_DOUBLE_LUMEN_F_C
        out["thesis_final_focus_metric_note"] = (
            "the thesis's double-lumen F_c (Fig. 1.23a); the simulated optics were calibrated on "
            "the single lumen, so the double-lumen value beside it is not a prediction of it")
    return out


def run_inspection_suite(record_frames: bool = False) -> dict:
    """The thesis's three cases (Sec. 1.3.5): double lumen, single lumen, burred single lumen.

    Returns the ``hose_cut_and_inspect`` JSON keys (the headline iterations and
    ``final_focus_metric`` are the double-lumen hose's, Fig. 1.23a's case), both clean hoses'
    final F_c (``final_focus_metric_by_kind``), what the optics were calibrated on (the single
    lumen just above T_f, :mod:`.microscope`), the thesis's 406.98 beside the double-lumen value
    with a note that it is not a prediction, plus ``cases`` with each case's summary.
    """
    res = {k: run_cut_and_inspect_sim(k, record_frames=record_frames)
           for k in ("double", "single", "single_burr")}
    d = res["double"]
    return {"centring_iterations": d.centring_iterations,
            "focus_iterations": d.focus_iterations,
            "final_focus_metric": round(d.final_focus_metric, 2),
            **focus_metric_labels({k: res[k].final_focus_metric for k in ("double", "single")}),
            "burr_case_detected": res["single_burr"].status == "failed"
            and bool(res["single_burr"].quality and res["single_burr"].quality.burr),
            "clean_cases_passed": d.status == "passed" and res["single"].status == "passed",
            "cases": {k: r.summary() for k, r in res.items()}}


def plot_inspection_sequence(result: InspectionResult, path: str | Path, max_frames: int = 8
                             ) -> Path:
    """Fig. 1.23-like PNG: evenly chosen frames from first (blurred) to last (inspected)."""
    import matplotlib.pyplot as plt

    frames = result.frames
    if not frames:
        raise ValueError("the result holds no frames (run with record_frames=True)")
    idx = np.unique(np.linspace(0, len(frames) - 1, min(max_frames, len(frames))).round()
                    .astype(int))
    cols = min(4, len(idx))
    rows = -(-len(idx) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.0 * cols, 2.5 * rows), squeeze=False)
    for ax in axes.ravel()[len(idx):]:
        ax.axis("off")
    for ax, k in zip(axes.ravel(), idx, strict=False):
        t, phase, rgb = frames[k]
        ax.imshow(rgb)
        ax.set_title(f"t={t:.1f} s {PHASES[phase]}", fontsize=8)
        ax.plot([rgb.shape[1] / 2], [rgb.shape[0] / 2], "r+", ms=8)
        ax.axis("off")
    why = "" if result.status == "passed" else f" ({result.reason.split(':')[0]})"
    fig.suptitle(f"{result.kind}: {result.status}{why} - final F_c = "
                 f"{result.final_focus_metric:.2f}, {result.centring_iterations} centring + "
                 f"{result.focus_iterations} focus moves", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
