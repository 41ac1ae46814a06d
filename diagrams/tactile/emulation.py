"""Emulated tactile bench for ``ura hw <tactile scenario> --emulate-devices`` and the tests.

:func:`emulated_tactile_bench` starts, in this process, the devices of the hardware tactile
station on real transports: the tactile board, the Hand-E (Modbus RTU) and the F/T sensor on
three ptys, coupled through what the gripper touches (``ura.systems.tactile.hil``: Hertz strip
of the stiffening pad law at the emulated jaw gap; the F/T reads its normal force plus seeded
noise), and the 3-joint bench wrist behind URA's LCM joint messages on ``memq://``
(``JointLcmEmulator``). What the gripper touches is the application's hardware cell:

* tactile_calibration, grasp_and_lift: a :class:`~ura.systems.tactile.hil.VirtualCable`
  centred between the jaws (radius: the first ``radii_mm`` entry for the calibration, 2 mm
  otherwise, or that of ``object_name``);
* cable_alignment: the first seeded trial's cable (radius, angle, offset:
  ``tactile_alignment.alignment_trials``), fixed in the world
  (:class:`~ura.systems.tactile.hil_scenes.AlignedCable`): the tactile frames show the line
  at the emulated wrist's current pose, so the corrective rotations / translations move it;
* connector_pull: the scenario's latched plug (R = 2 mm, ``plug_length``, ``latch_stiffness``;
  :class:`~ura.systems.tactile.hil_scenes.LatchedPlug`) gripped with a stiff insulation law
  (``PLUG_F_REF`` at ``PLUG_D_REF``) and sheared on the pads with the scenario's
  ``PadShearModel`` stiffness, the model ``ura sim connector_pull`` predicts with.

LCM (the in-process wrist): the emulator speaks the real messages over the station's
``memq://`` DrakeLcm, but it is never a Python ``DrakeLcm.Subscribe`` handler: the station's
``LcmInterfaceSystem`` dispatches handlers inside ``Simulator.AdvanceTo``, which releases the
GIL, and pydrake 1.51 runs a Python handler there without taking it back, so with the board,
Hand-E and F/T emulator threads running Python at the same time the process segfaults
(reproduced: a bare ``memq`` Subscribe handler + LcmInterfaceSystem + two numpy threads
crashes within seconds; without the Python handler it does not). Nor may the emulator run
its own loop (``JointLcmEmulator.run``) on that DrakeLcm: two threads handling one DrakeLcm
deadlock (reproduced). Instead :class:`LcmPump` receives the commands with a C++
``LcmSubscriberSystem`` (its handler copies bytes, no Python) and serves the emulator from
the runner's monitor (``run_tactile_hardware(on_step=bench.pump)``: the simulator's thread,
GIL held): each command steps the emulated joints by the command's utime and is answered
with a status on the same DrakeLcm. The DrakeLcm is owned by :class:`EmulatedTactileBench`
and outlives every diagram built on it inside the ``with`` block.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ura.models.hande import PAD_MU, TACTILE_PADS
from ura.systems.tactile.calibration import CalibrationTable
from ura.systems.tactile.connector import PadShearModel
from ura.systems.tactile.hil import TactileGripperHIL, VirtualCable
from ura.systems.tactile.hil_scenes import AlignedCable, LatchedPlug, PadKinematics
from ura.systems.tactile.objects import OBJECTS
from ura.systems.tactile.taxels import TaxelArrayParams

from ..scenario import Scenario, ScenarioError
from ..scenario_tactile import TactileSpec
from .station import TactileDevices

CONNECTOR_RADIUS = 2.0e-3  # [m] the plug of connector_pull (as in the simulated fixture)
# The plug's insulation (a simulation choice): 30 N per pad at 1 mm of indentation, m = 1.5.
# The tactile estimate (Eq. 1.2 through the inverse readout map, READOUT_PRESSURE_MAP) reads
# ~0.85 of the true force of a Hertz strip spanning the pad (static check; its tails beyond
# the edge taxels), so the 15 N clamp target sits near 17.6 N true, (17.6 / 30)^(2/3) =
# 0.7 mm: ~7 of the Hand-E's 0.098 mm per finger position counts of authority (with the
# former linear map it was ~30 N true at 1 mm).
PLUG_F_REF, PLUG_D_REF = 30.0, 1.0e-3


class PumpedLcm:
    """The emulator's view of the station's DrakeLcm: ``Publish`` goes to it; ``Subscribe``
    hands the handler to :class:`LcmPump` instead of DrakeLcm (module docstring)."""

    def __init__(self, lcm: Any) -> None:
        self.lcm = lcm
        self.handlers: dict[str, Any] = {}

    def Publish(self, channel: str, buffer: bytes, time_sec: float | None = None) -> None:
        self.lcm.Publish(channel, buffer)

    def Subscribe(self, channel: str, handler: Any) -> None:
        self.handlers[channel] = handler

    def get_lcm_url(self) -> str:
        return self.lcm.get_lcm_url()


_PumpedLcm = PumpedLcm  # the former private name, kept as an alias


class LcmPump:
    """Serves an in-process LCM emulator on the caller's thread (module docstring):
    :meth:`pump` hands every new command on ``channel`` to the emulator's handler."""

    def __init__(self, lcm: Any, view: _PumpedLcm, channel: str, message_type: type) -> None:
        from pydrake.common.value import AbstractValue
        from pydrake.systems.lcm import LcmSubscriberSystem

        self._sub = LcmSubscriberSystem.Make(channel, message_type, lcm)
        self._value = AbstractValue.Make(message_type())
        self._handler = view.handlers[channel]
        self._count = 0
        self.served = 0

    def pump(self) -> None:
        n = self._sub.WaitForMessage(self._count, self._value, 1e-6)
        if n > self._count:
            self._count = n
            self._handler(self._value.get_value().encode())
            self.served += 1


@dataclass
class EmulatedTactileBench:
    """The emulated devices (module docstring): ``hil`` (board, Hand-E, F/T), ``wrist``
    (JointLcmEmulator), ``lcm`` (its DrakeLcm), ``calibration`` (the cable's bench
    calibration table), ``cable`` (the VirtualCable: radius, compliance), ``scene`` (what
    the gripper touches: the cable, an AlignedCable or a LatchedPlug)."""

    hil: TactileGripperHIL
    wrist: Any
    lcm: Any
    calibration: CalibrationTable
    cable: VirtualCable
    scene: Any
    pump_: LcmPump | None = None
    info: dict[str, Any] = field(default_factory=dict)

    def pump(self) -> None:
        """Serve the wrist emulator (call on the simulator's thread: the runner's monitor)."""
        if self.pump_ is not None:
            self.pump_.pump()

    @property
    def tactile_port(self) -> str:
        return self.hil.tactile_port

    @property
    def gripper_port(self) -> str:
        return self.hil.gripper_port

    @property
    def ft_port(self) -> str | None:
        return self.hil.ft_port

    def devices(self) -> TactileDevices:
        return TactileDevices(self.tactile_port, self.gripper_port, ft_port=self.ft_port,
                              lcm=self.lcm)

    def truth(self) -> dict[str, Any]:
        """The emulation's ground truth now (JSON-ready): the wrist joints, and the cable's
        true pose on the pad (AlignedCable) or the plug's pull force and pad shear
        (LatchedPlug) at the emulated jaw gap."""
        out: dict[str, Any] = {**self.info, "wrist_q": [float(v) for v in self.wrist.q],
                               "gap_mm": self.hil.gripper.gap * 1e3}
        s = self.scene
        if isinstance(s, AlignedCable):
            a, d = s.true_pose()
            out.update(true_angle_deg=math.degrees(a), true_offset_mm=d * 1e3)
        elif isinstance(s, LatchedPlug):
            gap = self.hil.gripper.gap
            out.update(pull_force_N=s.pull_force(gap), pad_shear_mm=s.shear(gap) * 1e3,
                       peak_pull_force_N=s.peak_pull_force,
                       normal_force_per_pad_N=float(s.force(gap)))
        return out


def bench_radius(scenario: Scenario, object_name: str | None = None) -> float:
    """[m] the virtual cable of the application's hardware cell (module docstring)."""
    if object_name:
        if object_name not in OBJECTS:
            raise ScenarioError(f"tactile hardware: unknown object {object_name!r}; known: "
                                f"{sorted(OBJECTS)}")
        return OBJECTS[object_name].radius
    if scenario.application == "tactile_calibration" and scenario.tactile:
        return scenario.tactile[0].radii_mm[0] * 1e-3
    if scenario.application == "cable_alignment":
        from .alignment import alignment_trials

        trials = alignment_trials(_spec(scenario))
        return trials[0].radius if trials else 2.0e-3
    return CONNECTOR_RADIUS


def _spec(scenario: Scenario) -> TactileSpec:
    return scenario.tactile[0] if scenario.tactile else TactileSpec()


def _scene(scenario: Scenario, variant: str, seed: int, object_name: str | None,
           wrist: Any) -> tuple[VirtualCable, Any, dict[str, Any]]:
    """(the cable, what the gripper touches, what to report about it) (module docstring)."""
    taxels = TaxelArrayParams(variant=variant, seed=seed, noise_std=0.003)
    R = bench_radius(scenario, object_name)
    spec = _spec(scenario)

    def wrist_q() -> np.ndarray:
        return wrist.q

    if scenario.application == "connector_pull":
        cable = VirtualCable(radius=R, F_ref=PLUG_F_REF, d_ref=PLUG_D_REF, taxels=taxels)
        pad = TACTILE_PADS[variant]
        Lc = min(spec.plug_length, pad.size[1])
        shear = PadShearModel(spec.pad_E, spec.pad_nu, pad.thickness, pad.size, Lc, R,
                              spec.clamp_force)
        k = shear.stiffness("spread")
        plug = LatchedPlug(cable, Lc, k, spec.latch_stiffness, mu=PAD_MU, wrist_q=wrist_q)
        return cable, plug, {"scene": "latched plug", "radius_mm": R * 1e3,
                             "k_shear_N_per_m": k, "latch_stiffness_N_per_m":
                             spec.latch_stiffness, "predicted_stop_force_N":
                             shear.predicted_stop_force(spec.threshold)}
    cable = VirtualCable(radius=R, taxels=taxels)
    if scenario.application == "cable_alignment":
        from .alignment import alignment_trials
        from .hardware import pad_kinematics_of

        t = alignment_trials(spec)[0]
        R_WP0, h, _ = pad_kinematics_of(scenario)
        scene = AlignedCable(cable, PadKinematics(R_WP0, h), t.angle, t.offset, wrist_q)
        return cable, scene, {"scene": "world-fixed cable", "radius_mm": R * 1e3,
                              "initial_angle_deg": math.degrees(t.angle),
                              "initial_offset_mm": t.offset * 1e3}
    # the cable's own bench calibration (noise-free, VirtualCable.calibration): the truth a
    # probing run on the emulated devices should identify
    return cable, cable, {"scene": "cable between the jaws", "radius_mm": R * 1e3,
                          "true_beta": cable.calibration().beta}


@contextlib.contextmanager
def emulated_tactile_bench(scenario: Scenario, object_name: str | None = None, *,
                           rate_hz: float = 200.0, seed: int = 0,
                           ft_noise_std: float = 0.02) -> Iterator[EmulatedTactileBench]:
    """Start the emulated devices (module docstring); stop them on exit."""
    from pydrake.lcm import DrakeLcm

    from ura.systems.hardware.emulators import JointLcmEmulator

    variant = "5x5"
    for m in scenario.models:
        if m.model.startswith("hande_tactile_"):
            variant = m.model.rsplit("_", 1)[-1]
    from ura.systems.hardware.lcmtypes.lcmt_ura_joint_command import lcmt_ura_joint_command

    lcm = DrakeLcm("memq://")
    view = _PumpedLcm(lcm)
    wrist = JointLcmEmulator(view, num_joints=3, name="wrist",
                             command_channel="TACTILE_WRIST_COMMAND",
                             status_channel="TACTILE_WRIST_STATUS", lower=-0.5, upper=0.5,
                             velocity_limit=0.5)
    cable, scene, info = _scene(scenario, variant, seed, object_name, wrist)
    pump = LcmPump(lcm, view, "TACTILE_WRIST_COMMAND", lcmt_ura_joint_command)
    wrist.publish_status()
    try:
        with TactileGripperHIL(scene, rate_hz=rate_hz, ft=True, ft_noise_std=ft_noise_std,
                               seed=seed) as hil:
            yield EmulatedTactileBench(hil, wrist, lcm, cable.calibration_table(), cable,
                                       scene, pump, info)
    finally:
        wrist.go_silent()  # before the pty devices stop and the DrakeLcm may be released


__all__ = ["EmulatedTactileBench", "LcmPump", "PumpedLcm", "bench_radius",
           "emulated_tactile_bench"]
