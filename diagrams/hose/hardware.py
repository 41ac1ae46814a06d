"""The Go/No-Go test on the hardware tactile station, against emulated devices (Sec. 1.3.3).

What ``ura hw grasp_and_lift --emulate-devices`` does for the tactile bench
(``diagrams/tactile/emulation.py``, ``hardware.py``), here for one Go/No-Go insertion: the
hardware tactile station (``make_tactile_station(hardware=True)``: the tactile board on its
serial port, the Hand-E over Modbus RTU, the 3-joint bench wrist over URA's LCM joint
messages) runs the same ``GoNoGoController`` as the simulated cell, through
:class:`StationCellAdapter` (the wrist's x joint is the insertion axis, the fingers close on
the hose), in real time. :func:`emulated_hose_bench` starts the devices on real transports
(two ptys + ``memq://``) coupled through
:class:`~ura.systems.tactile.hil_scenes.HoseOnPin`: the hose strip on the pads
sheared by the pin fit's axial force at the emulated wrist's travel
(``ura.systems.hose.fit``: F = (s - engage) / (1 / k_unit + 1 / 2 k_shear), k_unit = the
pin fit in series with the hose column), so the board's frames carry the indicator.

Entry points: :func:`hw_command` (``ura hw hose_go_nogo [--emulate-devices]`` once
``diagrams/cli.py`` routes the hose settings type to it, as it routes the tactile and climber
ones) and::

    python -m ura.diagrams.hose.hardware [--inner-diameter-mm 1.5] [--pin go|nogo] [--json]

What remains for the real cell: the UR5e's Cartesian TCP interface (the bench wrist has no
second lateral axis, so no spiral search on hardware), the collector / support / cutter /
microscope sequence on hardware (the workflow's device ports are ready: cutter and camera
systems exist), a calibration of k_shear on the real pads.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, Context, DiagramBuilder, LeafSystem

from ura.models.hande import PAD_MU
from ura.systems.hose.fit import HoseSpec, PinFit, face_stiffness
from ura.systems.hose.gonogo import DECISION_NAMES, GoNoGoController, GoNoGoParams
from ura.systems.tactile.hil import TactileGripperHIL, VirtualCable
from ura.systems.tactile.hil_scenes import HoseOnPin
from ura.systems.tactile.taxels import TaxelArrayParams

from ..app import add_logger, collect_logs
from ..scenario import Scenario, load_scenario
from ..tactile.station import TactileDevices, make_tactile_station
from .common import gauge_of, grasp_of, hose_of, pins_of, probe_of, spec_of

SQUEEZE = 0.35e-3  # [m] finger command inside the hose radius
HOSE_F_REF, HOSE_D_REF = 10.0, 0.5e-3  # [N] per pad at [m] indentation: the hose wall's law


class StationCellAdapter(LeafSystem):
    """Cell-frame TCP <-> the tactile station's bench wrist and fingers (stateless).

    Inputs ``tcp_desired`` (3,) [m], ``gripper`` (1,), ``wrist_state`` (6,); outputs
    ``wrist_desired_state`` (6,) (x = tcp_x - start_x), ``finger_desired_state`` (4,)
    (closed: radius - SQUEEZE; open: radius + 1 mm), ``tcp_state`` (3,) = start + (wrist x,
    0, 0)."""

    def __init__(self, start: np.ndarray, radius: float) -> None:
        super().__init__()
        self._start = np.asarray(start, float)
        self._R = float(radius)
        self._cmd = self.DeclareVectorInputPort("tcp_desired", 3)
        self._grip = self.DeclareVectorInputPort("gripper", 1)
        self._wrist = self.DeclareVectorInputPort("wrist_state", 6)
        for name, n, fn, port in (("wrist_desired_state", 6, self._wd, self._cmd),
                                  ("finger_desired_state", 4, self._fd, self._grip),
                                  ("tcp_state", 3, self._tcp, self._wrist)):
            self.DeclareVectorOutputPort(name, n, fn, prerequisites_of_calc={
                self.input_port_ticket(port.get_index())})

    def _wd(self, context: Context, output: BasicVector) -> None:
        x = float(self._cmd.Eval(context)[0]) - self._start[0]
        output.SetFromVector([x, 0.0, 0.0, 0.0, 0.0, 0.0])

    def _fd(self, context: Context, output: BasicVector) -> None:
        q = self._R - SQUEEZE if float(self._grip.Eval(context)[0]) > 0.5 else self._R + 1e-3
        output.SetFromVector([q, q, 0.0, 0.0])

    def _tcp(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._start + [float(self._wrist.Eval(context)[0]), 0.0, 0.0])


def unit_stiffness(hose: HoseSpec, pin: float, column_length: float) -> float:
    """[N/m] the pin fit in series with the hose column (0 with clearance)."""
    k_fit = PinFit(hose, pin).k_fit
    return 0.0 if k_fit <= 0 else 1.0 / (1.0 / k_fit + 1.0 / face_stiffness(hose,
                                                                              column_length))


@contextlib.contextmanager
def emulated_hose_bench(scenario: Scenario, inner_diameter: float, pin: str = "go", *,
                        seed: int = 0, rate_hz: float = 200.0) -> Iterator[Any]:
    """Board + Hand-E on ptys and the LCM wrist, coupled through :class:`HoseOnPin`."""
    from pydrake.lcm import DrakeLcm

    from ura.systems.hardware.emulators import JointLcmEmulator
    from ura.systems.hardware.lcmtypes.lcmt_ura_joint_command import lcmt_ura_joint_command

    from ..tactile.emulation import EmulatedTactileBench, LcmPump, PumpedLcm

    spec = spec_of(scenario)
    hose, grasp = hose_of(spec, inner_diameter), grasp_of(spec)
    d_pin = pins_of(spec)[0 if pin == "go" else 1]
    lcm = DrakeLcm("memq://")
    view = PumpedLcm(lcm)
    wrist = JointLcmEmulator(view, num_joints=3, name="wrist",
                             command_channel="TACTILE_WRIST_COMMAND",
                             status_channel="TACTILE_WRIST_STATUS", lower=-0.5, upper=0.5,
                             velocity_limit=0.5)
    taxels = TaxelArrayParams(variant="5x5", seed=seed, noise_std=spec.noise_std)
    cable = VirtualCable(radius=0.5 * hose.outer_diameter, F_ref=HOSE_F_REF, d_ref=HOSE_D_REF,
                         taxels=taxels)
    k_sh = grasp.k_shear(hose)
    scene = HoseOnPin(cable, grasp.contact_length, k_sh, 1.0, mu=PAD_MU,
                      wrist_q=lambda: wrist.q, engage=gauge_of(spec).engage_depth,
                      k_unit=unit_stiffness(hose, d_pin, grasp.column_length))
    info = {"scene": "hose on a Go/No-Go pin", "inner_diameter_mm": inner_diameter * 1e3,
            "pin": pin, "pin_diameter_mm": d_pin * 1e3, "k_unit_N_per_m": scene.k_unit,
            "k_shear_N_per_m": k_sh}
    pump = LcmPump(lcm, view, "TACTILE_WRIST_COMMAND", lcmt_ura_joint_command)
    wrist.publish_status()
    try:
        with TactileGripperHIL(scene, rate_hz=rate_hz, seed=seed) as hil:
            yield EmulatedTactileBench(hil, wrist, lcm, cable.calibration_table(), cable,
                                       scene, pump, info)
    finally:
        wrist.go_silent()


def run_gonogo_hardware(scenario: Scenario, devices: TactileDevices, *,
                        start_delay: float = 1.0, duration: float = 4.0,
                        before_start: Callable[[], None] | None = None,
                        on_step: Callable[[], None] | None = None) -> dict[str, Any]:
    """One Go/No-Go insertion on the hardware station in real time (module docstring)."""
    from pydrake.systems.framework import EventStatus

    from ura.systems.hardware import wait_for_status
    from ura.systems.tactile.hardware import TactileFaultPolicy

    spec = spec_of(scenario)
    devices.policy = devices.policy or TactileFaultPolicy(allow_saturation=True)
    b = DiagramBuilder()
    st = make_tactile_station(scenario, hardware=True, devices=devices)
    b.AddSystem(st.diagram)
    start = np.zeros(3)
    ad = b.AddNamedSystem("hose.adapter", StationCellAdapter(start, 0.5e-3 *
                                                             spec.outer_diameter_mm))
    ctrl = b.AddNamedSystem("hose.gonogo", GoNoGoController(
        GoNoGoParams(spec.s_t_mm * 1e-3, probe_of(spec)), start, delay=start_delay))
    b.Connect(ctrl.GetOutputPort("tcp_desired"), ad.GetInputPort("tcp_desired"))
    b.Connect(ctrl.GetOutputPort("gripper"), ad.GetInputPort("gripper"))
    b.Connect(st.port(0, "wrist_state"), ad.GetInputPort("wrist_state"))
    b.Connect(ad.GetOutputPort("tcp_state"), ctrl.GetInputPort("tcp_state"))
    b.Connect(st.port(0, "centroid"), ctrl.GetInputPort("centroid"))
    for n in ("wrist_desired_state", "finger_desired_state"):
        b.Connect(ad.GetOutputPort(n), st.input(0, n))
    loggers = {"status": add_logger(b, ctrl.GetOutputPort("status"), "status", 0.02),
               "wrist": add_logger(b, st.port(0, "wrist_state"), "wrist", 0.02)}
    diagram = b.Build()
    sim = Simulator(diagram)
    sim.set_target_realtime_rate(1.0)

    def monitor(root: Context) -> EventStatus:
        if on_step is not None:
            on_step()
        code = float(st.port(0, "fault").Eval(st.diagram.GetMyContextFromRoot(root))[0])
        return (EventStatus.ReachedTermination(diagram, f"device fault {code:g}") if code
                else EventStatus.Succeeded())

    sim.set_monitor(monitor)
    wall0 = time.perf_counter()
    fault = None
    try:
        if before_start is not None:
            before_start()
        if "wrist" in st.hardware_ports:
            wait_for_status(st.lcm, st.hardware_ports["wrist"], 2.0)
        sim.Initialize()
        sim.AdvanceTo(duration)
    except Exception as exc:  # noqa: BLE001 - report, then the devices close below
        fault = f"{type(exc).__name__}: {exc}"
    finally:
        for s in st.devices.values():
            if hasattr(s, "close"):
                s.close()
    data = collect_logs(type("A", (), {"loggers": loggers})(), sim.get_context())
    last = data["status"][-1] if len(data["time"]) else np.full(5, math.nan)
    return {"scenario": scenario.name, "backend": "hardware",
            "time_s": sim.get_context().get_time(), "wall_time_s": time.perf_counter() - wall0,
            "fault": fault, "decision": DECISION_NAMES.get(int(last[0]), "?"),
            "s_stop_mm": float(last[2] * 1e3), "C_I_at_stop_mm": float(last[3] * 1e3),
            "C_I_max_mm": float(last[4] * 1e3)}


def hw_command(args: argparse.Namespace, scenario: Scenario) -> int:
    """``ura hw hose_go_nogo`` with the CLI's namespace (``emulate_devices``, ``tactile_port``,
    ``gripper_port``, ``wrist_lcm`` / ``lcm_url``, ``duration``, ``json``): one Go test of a
    nominal hose on the Go pin (emulated), or the test on the real devices' ports. The other
    hose applications need the UR5e cell (module docstring): a ScenarioError says so."""
    from ..scenario import ScenarioError

    if scenario.application != "hose_go_nogo":
        raise ScenarioError(HW_MISSING_FOR.format(scenario.application))
    duration = float(args.duration) if getattr(args, "duration", None) else 4.0
    with contextlib.ExitStack() as stack:
        if getattr(args, "emulate_devices", False):
            spec = spec_of(scenario)
            bench = stack.enter_context(emulated_hose_bench(scenario,
                                                            spec.nominal_id_mm * 1e-3, "go"))
            out = run_gonogo_hardware(scenario, bench.devices(), duration=duration,
                                      before_start=bench.wrist.publish_status,
                                      on_step=bench.pump)
            out["emulation"] = bench.info
        else:
            if not (getattr(args, "tactile_port", None) and getattr(args, "gripper_port", None)):
                raise ScenarioError("ura hw hose_go_nogo: give --tactile-port and "
                                    "--gripper-port (+ --wrist-lcm), or --emulate-devices")
            lcm = None
            if getattr(args, "wrist_lcm", False):
                from pydrake.lcm import DrakeLcm

                url = getattr(args, "lcm_url", None)
                lcm = DrakeLcm(url) if url else DrakeLcm()
            out = run_gonogo_hardware(scenario, TactileDevices(
                args.tactile_port, args.gripper_port, lcm=lcm), duration=duration)
    if getattr(args, "json", False):
        sys.stdout.write(json.dumps(out, indent=2) + "\n")
    else:
        print(out, file=sys.stderr)
    return 0 if out["fault"] is None else 1


HW_MISSING_FOR = ("ura hw {}: the hardware hose cell runs the Go/No-Go test only "
                  "(hose_go_nogo); this application needs the UR5e's Cartesian TCP interface")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m ura.diagrams.hose.hardware",
                                description="One Go/No-Go test on the emulated tactile "
                                "board + Hand-E + LCM wrist")
    p.add_argument("scenario", nargs="?", default="hose_go_nogo")
    p.add_argument("--inner-diameter-mm", type=float, default=1.6)
    p.add_argument("--pin", choices=("go", "nogo"), default="go")
    p.add_argument("--json", action="store_true")
    a = p.parse_args(argv)
    sc = load_scenario(a.scenario)
    with emulated_hose_bench(sc, a.inner_diameter_mm * 1e-3, a.pin) as bench:
        out = run_gonogo_hardware(sc, bench.devices(), before_start=bench.wrist.publish_status,
                                  on_step=bench.pump)
        out["emulation"] = bench.info
    if a.json:
        sys.stdout.write(json.dumps(out, indent=2) + "\n")
    else:
        print(out, file=sys.stderr)
    return 0 if out["fault"] is None else 1


if __name__ == "__main__":
    raise SystemExit(main())
