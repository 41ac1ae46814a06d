"""The microscope loop (thesis Sec. 1.3.4-1.3.5, Algorithms 1 and 2, Fig. 1.23): the simulated
microscope (RgbdSensor + VTK + thin-lens blur) closing centring and focus on the three hose
sections, and the hardware camera sources (image folder, OpenCV VideoCapture) on PNGs in tmp."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from ura.systems.hose.microscope import ImageFolderSource, VideoCaptureSource
from ura.systems.hose.microscope_control import (
    CONVERGED,
    FAILED,
    AutofocusParams,
    MicroscopeAutofocus,
)
from ura.systems.hose.microscope_sim import plot_inspection_sequence, run_cut_and_inspect_sim
from ura.systems.hose.vision import defocus_blur, focus_measure

T_F = 400.0  # thesis


@pytest.fixture(scope="module")
def results():
    return {k: run_cut_and_inspect_sim(k) for k in ("double", "single", "single_burr")}


@pytest.mark.parametrize("kind", ["double", "single"])
def test_clean_sections_centred_and_focused(results, kind):
    r = results[kind]
    assert r.status == "passed", r.reason
    assert r.final_focus_metric >= T_F
    assert r.final_centring_px <= 10.0  # epsilon
    assert r.centring_iterations >= 1 and r.focus_iterations >= 1
    # the first frames are blurred: Algorithm 2 starts 27 mm beyond the focus
    assert r.focus_history[0] < 0.25 * T_F  # ~70: the noise floor plus little edge energy
    assert not r.quality.burr and r.quality.excess < 0.07


def test_burr_case_detected_as_failure(results):
    r = results["single_burr"]
    assert r.status == "failed"
    assert r.quality is not None and r.quality.burr and "burrs" in r.reason
    assert r.final_focus_metric >= T_F  # focus itself worked; the section is rejected
    assert r.quality.offset_px > 4.0  # the burrs pull the centroid off the section's centre


def test_same_run_twice_same_numbers(results):
    again = run_cut_and_inspect_sim("double", record_frames=False)
    ref = results["double"]
    assert again.centring_iterations == ref.centring_iterations
    assert again.focus_iterations == ref.focus_iterations
    assert again.final_focus_metric == pytest.approx(ref.final_focus_metric, rel=1e-9)


def test_focus_from_the_near_side_and_the_literal_pseudocode():
    near = run_cut_and_inspect_sim("double", offset_C=(3e-4, 2e-4, -0.008),
                                   record_frames=False)
    assert near.status == "passed" and near.final_focus_metric >= T_F, near.reason
    # the thesis's loop read literally never reverses direction: from 25.5 mm beyond the focus
    # it ends short of it (module docstring of microscope_control); the default gets there
    off = (6e-4, -4e-4, 0.0255)
    lit = run_cut_and_inspect_sim("single", off, autofocus=AutofocusParams(literal=True),
                                  record_frames=False)
    assert lit.status == "failed" and "focus not reached" in lit.reason
    assert lit.final_focus_metric < T_F
    rev = run_cut_and_inspect_sim("single", off, record_frames=False)
    assert rev.status == "passed" and rev.final_focus_metric >= T_F


def test_frame_sequence_png(results, tmp_path):
    p = plot_inspection_sequence(results["double"], tmp_path / "fig_1_23_double.png")
    img = cv2.imread(str(p))
    assert img is not None and img.shape[0] > 200 and img.shape[1] > 600


def _frames(tmp_path, n_sharp=2):
    """PNG frames of a drawn annulus, blurred less and less (the last n_sharp sharp)."""
    img = np.full((240, 320, 3), 255, np.uint8)
    cv2.circle(img, (170, 110), 60, (30, 80, 210), -1)
    cv2.circle(img, (170, 110), 30, (255, 255, 255), -1)
    cocs = [24.0, 12.0, 6.0, 3.0] + [0.0] * n_sharp
    frames = [defocus_blur(img, c, 0.0) for c in cocs]
    for k, f in enumerate(frames):
        cv2.imwrite(str(tmp_path / f"frame_{k:03d}.png"), cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    return frames


def test_image_folder_source_drives_autofocus(tmp_path):
    frames = _frames(tmp_path)
    f = [focus_measure(x) for x in frames]
    t_f = 0.5 * (f[3] + f[4])  # T_f is image-dependent: between the last blurred and sharp
    b = DiagramBuilder()
    src = b.AddSystem(ImageFolderSource(tmp_path, period=0.5))
    foc = b.AddSystem(MicroscopeAutofocus(AutofocusParams(t_f=t_f), 320, 240))
    b.Connect(src.GetOutputPort("color_image"), foc.GetInputPort("color_image"))
    sim = Simulator(b.Build())
    sim.AdvanceTo(3.0)
    st = foc.loop_state(foc.GetMyContextFromRoot(sim.get_context()))
    assert st.status == CONVERGED
    assert st.iteration == 4  # frames 0..3 each improve: four "closer" moves
    np.testing.assert_allclose(st.p_C, [0.0, 0.0, -4 * 0.010], atol=1e-12)
    assert st.history[-1] == pytest.approx(f[4], rel=1e-6)  # PNG is lossless
    with pytest.raises(ValueError, match="no .*png"):
        ImageFolderSource(tmp_path / "missing")


def test_video_capture_source_reads_frames(tmp_path):
    frames = _frames(tmp_path, n_sharp=1)
    src = VideoCaptureSource(str(tmp_path / "frame_%03d.png"), 320, 240, period=0.1)
    sim = Simulator(src)
    seen = []
    for k in range(len(frames)):
        sim.AdvanceTo(0.1 * k + 1e-6)
        rgb = np.asarray(src.get_output_port(0).Eval(sim.get_context()).data)[:, :, :3]
        seen.append(focus_measure(rgb))
    want = [focus_measure(f) for f in frames]
    np.testing.assert_allclose(seen, want, rtol=1e-6)  # same frames, in order
    sim.AdvanceTo(1.0)  # past the end: grabs fail, the last frame is held and counted
    assert src.failed_grabs(sim.get_context()) >= 1
    src.close()
    with pytest.raises(ValueError, match="cannot be opened"):
        VideoCaptureSource(str(tmp_path / "nothing_%03d.png"))


def test_autofocus_fails_when_the_image_never_sharpens(tmp_path):
    _frames(tmp_path, n_sharp=0)
    b = DiagramBuilder()
    src = b.AddSystem(ImageFolderSource(tmp_path, period=0.5))
    foc = b.AddSystem(MicroscopeAutofocus(AutofocusParams(max_iterations=12), 320, 240))
    b.Connect(src.GetOutputPort("color_image"), foc.GetInputPort("color_image"))
    sim = Simulator(b.Build())
    sim.AdvanceTo(10.0)
    st = foc.loop_state(foc.GetMyContextFromRoot(sim.get_context()))
    assert st.status == FAILED and "focus not reached" in st.reason
    assert math.isfinite(st.metric) and st.metric < T_F


def test_camera_source_picks_the_kind(tmp_path):
    from ura.systems.hose.microscope import camera_source

    _frames(tmp_path, n_sharp=1)
    assert isinstance(camera_source(tmp_path), ImageFolderSource)
    cap = camera_source(str(tmp_path / "frame_%03d.png"), period=0.1, width=320, height=240)
    assert isinstance(cap, VideoCaptureSource)
    cap.close()
    with pytest.raises(ValueError, match="cannot be opened"):
        camera_source(str(tmp_path / "none_%03d.png"))
