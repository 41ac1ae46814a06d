"""The digital microscope's camera port: simulated (Drake RgbdSensor + thin-lens blur) or real.

Every source outputs ``color_image`` (Drake ``ImageRgba8U``, (H, W, 4) uint8, alpha 255), the
port the vision systems of :mod:`ura.systems.hose.microscope_control` read:

* simulation: :func:`add_simulated_microscope` adds a ``RgbdSensor`` (``RenderEngineVtk``,
  headless) looking along +Z_C at a white backlight plate, and a :class:`DepthOfFieldBlur` that
  blurs the rendered colour image by the thin-lens circle of confusion of the hose face's distance
  (read from the depth image: the median depth of the pixels in front of the backlight), see
  :mod:`ura.systems.hose.vision`;
* hardware: :class:`VideoCaptureSource` (an OpenCV ``VideoCapture`` device index or URL) or
  :class:`ImageFolderSource` (the PNG/JPG files of a folder in name order, one per period, the
  last one repeated; for replaying a recorded session or an emulated camera).

How the simulated images are scaled so that the thesis's T_f = 400 (Algorithm 2) means the same:
F = Var(Laplacian) (Eq. 1.16) grows with the share of edge pixels, their contrast and sharpness and
with the sensor noise, so it depends on resolution, field of view, intensity range and optics.
The simulated microscope is fixed to: 640 x 480 px; 5.0 mm field width at the 100 mm focus
distance (7.8 um per px; the 2.5 / 3.2 mm sections span 320 / 410 px); 8-bit intensities with the
blue hose at grey ~80 on a white (255) backlight; an aperture of 0.25 mm (f = 10 mm at f/40: the
blur disk is 2.9 px at 10 mm and 7.6 px at 30 mm of defocus), an in-focus point spread sigma_0 =
0.2 px, and Gaussian read noise of 4 DN per channel (its floor in F: 20 x 0.45 x 4^2 ~ 140).

What was calibrated, on which hose, and why: these optics were tuned on the SINGLE-lumen section
(1.25 mm) so that, in focus, it lands just above T_f (F ~ 405-420): the thesis's single-lumen
samples pass Algorithm 2 (Fig. 1.23b), so the single lumen must cross T_f in focus and only in
focus. With the same optics the DOUBLE-lumen section (1.6 mm: more edge pixels) gives F ~ 575-585
in focus. The thesis's F_c = 406.98 (Fig. 1.23a, Sec. 1.3.5) is the DOUBLE-lumen hose's final
value: this simulation does not reproduce it (~ 575 against 407), and the single lumen's ~ 410 is
a calibration target, not a prediction of 406.98. Measured (``microscope_sim.focus_curve``),
single / double lumen: in focus (within +-2 mm) ~ 405-420 / ~ 575-585, 280 / 380 at 5 mm,
115 / 140 at 10 mm and ~ 70 at 30 mm, so T_f = 400 is passed only in focus. A real microscope's
T_f has to be set the same way, from its own in-focus and defocused frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    Box,
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    GeometryInstance,
    MakeRenderEngineVtk,
    PerceptionProperties,
    RenderCameraCore,
    RenderEngineVtkParams,
    RenderLabel,
    Rgba,
    SceneGraph,
)
from pydrake.math import RigidTransform
from pydrake.systems.framework import Context, DiagramBuilder, LeafSystem
from pydrake.systems.sensors import CameraInfo, ImageDepth32F, ImageRgba8U, RgbdSensor

from .vision import circle_of_confusion, defocus_blur

RENDERER = "ura_microscope_vtk"
BACKLIGHT_GAP = 0.08  # [m] backlight plate behind the focus plane


@dataclass(frozen=True)
class MicroscopeOptics:
    """The simulated microscope (module docstring). SI units; pixels where named."""

    width: int = 640
    height: int = 480
    field_width: float = 0.0050  # [m] object-side width of the image at s_focus
    s_focus: float = 0.100  # [m] focus (working) distance
    focal_length: float = 0.010  # [m]
    f_number: float = 40.0  # aperture diameter A = f / N = 0.25 mm
    sigma0_px: float = 0.20  # [px] in-focus point spread
    read_noise_dn: float = 4.0  # [8-bit DN] Gaussian sensor read noise, after the blur
    seed: int = 0  # noise seed; frame k's noise is drawn from (seed, t [us])

    @property
    def pixel_at_focus(self) -> float:
        """[m/px] object-side pixel size at the focus distance."""
        return self.field_width / self.width

    @property
    def sensor_pitch(self) -> float:
        """[m] sensor pixel pitch (thin-lens magnification f / (s_f - f))."""
        return self.pixel_at_focus * self.focal_length / (self.s_focus - self.focal_length)

    @property
    def fov_y(self) -> float:
        """[rad] vertical field of view of the pinhole camera."""
        return 2.0 * math.atan(0.5 * self.pixel_at_focus * self.height / self.s_focus)

    def coc_px(self, s: float) -> float:
        """[px] thin-lens blur-disk diameter for the hose face at distance s [m]."""
        return circle_of_confusion(s, self.s_focus, self.focal_length,
                                   self.f_number) / self.sensor_pitch


def rgba_value(rgb: np.ndarray) -> AbstractValue:
    """An AbstractValue holding an ImageRgba8U of an (H, W, 3|4) uint8 array."""
    img = np.asarray(rgb, np.uint8)
    out = ImageRgba8U(img.shape[1], img.shape[0])
    out.mutable_data[:, :, :3] = img[:, :, :3]
    out.mutable_data[:, :, 3] = 255
    return AbstractValue.Make(out)


def image_array(image: ImageRgba8U) -> np.ndarray:
    """(H, W, 3) uint8 RGB copy of a Drake colour image."""
    return np.array(image.data[:, :, :3], np.uint8, copy=True)


class DepthOfFieldBlur(LeafSystem):
    """Thin-lens defocus of a rendered frame (module docstring; vision.defocus_blur).

    Inputs: ``color_image`` (ImageRgba8U), ``depth_image`` (ImageDepth32F [m]).
    Outputs: ``color_image`` (ImageRgba8U, blurred, plus the sensor's read noise drawn from
    (seed, time), so a frame is a pure function of the inputs and the time: two runs give the same
    frames), ``object_distance`` (1,) [m] (the median depth of the pixels in front of the
    backlight; the backlight distance when none). No state (cached by Drake).
    """

    def __init__(self, optics: MicroscopeOptics) -> None:
        super().__init__()
        self.optics = optics
        w, h = optics.width, optics.height
        self._c = self.DeclareAbstractInputPort("color_image",
                                                AbstractValue.Make(ImageRgba8U(w, h)))
        self._d = self.DeclareAbstractInputPort("depth_image",
                                                AbstractValue.Make(ImageDepth32F(w, h)))
        self.DeclareAbstractOutputPort("color_image", lambda: AbstractValue.Make(
            ImageRgba8U(w, h)), self._blur)
        self.DeclareVectorOutputPort("object_distance", 1, lambda c, o: o.SetFromVector(
            [self.distance(c)]))

    def distance(self, context: Context) -> float:
        depth = np.asarray(self._d.Eval(context).data)[:, :, 0]
        far = self.optics.s_focus + BACKLIGHT_GAP - 0.01
        near = depth[np.isfinite(depth) & (depth < far)]
        return float(np.median(near)) if near.size else far + 0.01

    def _blur(self, context: Context, out: AbstractValue) -> None:
        rgba = np.asarray(self._c.Eval(context).data)
        o = self.optics
        blurred = defocus_blur(rgba[:, :, :3], o.coc_px(self.distance(context)), o.sigma0_px)
        if o.read_noise_dn > 0:
            rng = np.random.default_rng([o.seed, int(round(context.get_time() * 1e6))])
            noisy = blurred + rng.normal(0.0, o.read_noise_dn, blurred.shape)
            blurred = np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
        img = out.get_mutable_value()
        img.mutable_data[:, :, :3] = blurred
        img.mutable_data[:, :, 3] = 255


@dataclass
class SimulatedMicroscope:
    """What :func:`add_simulated_microscope` added: the sensor and the blur (its output 0 is
    the microscope's ``color_image``)."""

    sensor: RgbdSensor
    blur: DepthOfFieldBlur
    optics: MicroscopeOptics

    def color_image_output_port(self):  # -> OutputPort
        return self.blur.GetOutputPort("color_image")


def add_simulated_microscope(builder: DiagramBuilder, scene_graph: SceneGraph,
                             X_WC: RigidTransform, optics: MicroscopeOptics | None = None,
                             name: str = "microscope") -> SimulatedMicroscope:
    """Add the camera (frame C at X_WC, looking along +Z_C), a VTK renderer if missing, the
    backlight plate at s_focus + 80 mm along +Z_C, and the thin-lens blur."""
    optics = MicroscopeOptics() if optics is None else optics
    if not scene_graph.HasRenderer(RENDERER):
        scene_graph.AddRenderer(RENDERER, MakeRenderEngineVtk(RenderEngineVtkParams()))
    src = scene_graph.RegisterSource(f"{name}_backlight")
    plate = GeometryInstance(X_WC @ RigidTransform([0.0, 0.0, optics.s_focus + BACKLIGHT_GAP]),
                             Box(0.3, 0.3, 0.002), f"{name}_backlight")
    props = PerceptionProperties()
    props.AddProperty("phong", "diffuse", Rgba(1.0, 1.0, 1.0, 1.0))
    props.AddProperty("label", "id", RenderLabel(100))
    gid = scene_graph.RegisterAnchoredGeometry(src, plate)
    scene_graph.AssignRole(src, gid, props)
    core = RenderCameraCore(RENDERER, CameraInfo(optics.width, optics.height, optics.fov_y),
                            ClippingRange(0.005, 1.0), RigidTransform())
    sensor = builder.AddNamedSystem(f"{name}_sensor", RgbdSensor(
        SceneGraph.world_frame_id(), X_WC, ColorRenderCamera(core, False),
        DepthRenderCamera(core, DepthRange(0.005, 1.0))))
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    blur = builder.AddNamedSystem(f"{name}_dof", DepthOfFieldBlur(optics))
    builder.Connect(sensor.color_image_output_port(), blur.GetInputPort("color_image"))
    builder.Connect(sensor.depth_image_32F_output_port(), blur.GetInputPort("depth_image"))
    return SimulatedMicroscope(sensor, blur, optics)


IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp")


class ImageFolderSource(LeafSystem):
    """The images of a folder as a camera: frame k = sorted file k, shown from (k - 1/2) period.

    Output: ``color_image`` (ImageRgba8U; the last image is held after the end; every file must
    have the first one's size). State: discrete frame index (advanced by a periodic update).
    Raises ValueError naming the folder when it has no image or a file cannot be read.
    """

    def __init__(self, folder: str | Path, period: float = 0.5) -> None:
        import cv2

        super().__init__()
        folder = Path(folder)
        files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES) \
            if folder.is_dir() else []
        if not files:
            raise ValueError(f"image folder {folder}: no {'/'.join(IMAGE_SUFFIXES)} files")
        frames = []
        for p in files:
            bgr = cv2.imread(str(p), cv2.IMREAD_COLOR)
            if bgr is None:
                raise ValueError(f"image folder {folder}: cannot read {p.name}")
            if frames and bgr.shape != frames[0].shape:
                raise ValueError(f"image folder {folder}: {p.name} is {bgr.shape[1]}x"
                                 f"{bgr.shape[0]}, the first image {frames[0].shape[1]}x"
                                 f"{frames[0].shape[0]}")
            frames.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
        self.files = tuple(files)
        self._frames = tuple(rgba_value(f) for f in frames)
        self._k = self.DeclareDiscreteState(1)
        # frame k from t = (k - 1/2) period: a consumer ticking at k period sees frame k
        self.DeclarePeriodicDiscreteUpdateEvent(float(period), 0.5 * float(period), self._next)
        h, w = frames[0].shape[:2]
        self.DeclareAbstractOutputPort("color_image", lambda: AbstractValue.Make(
            ImageRgba8U(w, h)), self._out, prerequisites_of_calc={self.xd_ticket()})

    def _next(self, context: Context, xd) -> None:
        k = context.get_discrete_state(self._k).GetAtIndex(0)
        xd.get_mutable_vector(self._k).SetAtIndex(0, min(k + 1, len(self._frames) - 1))

    def _out(self, context: Context, out: AbstractValue) -> None:
        k = int(context.get_discrete_state(self._k).GetAtIndex(0))
        out.SetFrom(self._frames[k])


class VideoCaptureSource(LeafSystem):
    """An OpenCV ``VideoCapture`` (device index or URL) as a camera, one grab per ``period``.

    Output: ``color_image`` (ImageRgba8U of the last grabbed frame, converted BGR -> RGB).
    State: abstract (the last frame and the count of failed grabs). The capture handle is the
    device (a resource, like a serial port), not state. Raises ValueError naming the device when
    it cannot be opened; a failed grab keeps the last frame and counts (``failed_grabs``).
    """

    def __init__(self, device: int | str, width: int = 640, height: int = 480,
                 period: float = 0.1) -> None:
        import cv2

        super().__init__()
        self.device = device
        self._cap = cv2.VideoCapture(device)
        if not self._cap.isOpened():
            raise ValueError(f"camera {device!r}: cannot be opened by OpenCV VideoCapture")
        self._cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
        self._cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
        self._s = self.DeclareAbstractState(AbstractValue.Make(
            (np.zeros((height, width, 3), np.uint8), 0)))
        self.DeclarePeriodicUnrestrictedUpdateEvent(float(period), 0.0, self._grab)
        self.DeclareAbstractOutputPort("color_image", lambda: AbstractValue.Make(
            ImageRgba8U(width, height)), self._out, prerequisites_of_calc={
                self.all_state_ticket()})

    def _grab(self, context: Context, state) -> None:
        import cv2

        frame, failed = context.get_abstract_state(0).get_value()
        ok, bgr = self._cap.read()
        if ok and bgr is not None:
            frame = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        else:
            failed += 1
        state.get_mutable_abstract_state(0).set_value((frame, failed))

    def failed_grabs(self, context: Context) -> int:
        return int(context.get_abstract_state(0).get_value()[1])

    def _out(self, context: Context, out: AbstractValue) -> None:
        frame = context.get_abstract_state(0).get_value()[0]
        out.SetFrom(rgba_value(frame))

    def close(self) -> None:
        self._cap.release()


def camera_source(device: int | str | Path, period: float = 0.5, width: int = 640,
                  height: int = 480) -> LeafSystem:
    """The hardware camera a scenario names: an int (a /dev/video index) or a URL / file pattern
    (``rtsp://...``, ``frames_%03d.png``) -> :class:`VideoCaptureSource`; a folder ->
    :class:`ImageFolderSource`. Raises ValueError naming the device when it cannot be used."""
    if isinstance(device, int) or (isinstance(device, str) and device.isdigit()):
        return VideoCaptureSource(int(device), width, height, period)
    if Path(device).is_dir():
        return ImageFolderSource(device, period)
    return VideoCaptureSource(str(device), width, height, period)
