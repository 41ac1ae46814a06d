"""The ``ura`` command line.

    ura sim [SCENARIO] [--meshcat] [--html FILE] [--log FILE.npz] [--plot FILE.png] [--json]
    ura hw  [SCENARIO] --lcm-url URL [...same outputs...]
    ura hw  climber_two_levels --serial-ports P1..P5 --sensors M:F | --emulate-boards
    ura models list [--json]
    ura scenarios list [--json]
    ura bench NAME [--json]
    ura rdf train --robot NAME [--order N]
    ura emulate {panda,joint} --lcm-url URL ...

``--json`` prints exactly one JSON object on stdout; logs and progress go to stderr. Errors in
user input print one clear message and exit with 2, before anything is built or simulated:
numbers (NaN, inf, out of range; argparse names the argument), files and folders (missing,
unreadable, binary, unwritable: ``--out``, ``--html``, ``--log``, ``--plot``, ``URA_CACHE``),
plugins (``--sensors`` of the wrong shape), unknown names (benchmarks, models, scenarios) and
scenario values (the file and the key path; see ``scenario.check_values``). Any other exception
is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .cli_validate import (
    check_cache_env,
    check_readable_file,
    check_resume_file,
    check_run_outputs,
    check_writable_dir,
    load_sensors_factory,
    nonempty,
    nonnegative_float,
    positive_float,
    positive_int,
)

DEFAULT_SCENARIO = "panda_joint_trajectory"
DEFAULT_LCM_URL = "udpm://239.255.76.67:7667?ttl=0"
log = logging.getLogger("ura")


def _add_run_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO, type=nonempty,
                   help=f"scenario name or YAML path (default: {DEFAULT_SCENARIO})")
    p.add_argument("--duration", type=nonnegative_float,
                   help="override the scenario duration [s] (>= 0)")
    p.add_argument("--meshcat", action="store_true",
                   help="serve Meshcat live (prints the URL) while running")
    p.add_argument("--html", type=Path, help="record the run to a static Meshcat HTML replay")
    p.add_argument("--log", type=Path, help="save the logged signals to an .npz file")
    p.add_argument("--plot", type=Path, help="plot commanded vs measured joints to a PNG")
    p.add_argument("--out", type=Path,
                   help="write <out>/<scenario>.{html,npz,png} (shorthand for the three above)")
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    p.add_argument("--csv", type=Path, metavar="FILE",
                   help="production data (an EPLAN CSV export) for the applications that read "
                   "one (warehouse_fill): overrides the scenario's app.csv")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--wait", action="store_true",
                   help="with --meshcat: keep serving after the run until Ctrl-C")


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (the full usage of ``ura hw`` is a screenful)."""

    def error(self, message: str) -> typing.NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="ura", description=__doc__.split("\n\n")[0])
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging on stderr")
    sub = parser.add_subparsers(dest="command", required=True)

    sim = sub.add_parser("sim", help="simulate a scenario against the MultibodyPlant")
    _add_run_arguments(sim)
    sim.add_argument("--realtime", type=nonnegative_float,
                     help="target real-time rate (default or 0: as fast as possible)")

    hw = sub.add_parser("hw", help="run a scenario against hardware ports (LCM)")
    _add_run_arguments(hw)
    hw.add_argument("--lcm-url", default=DEFAULT_LCM_URL, type=nonempty,
                    help=f"LCM URL of the robots' drivers (default: {DEFAULT_LCM_URL})")
    climber = hw.add_argument_group("climber (application climber: five Marlin boards)")
    climber.add_argument("--serial-ports", nargs=5, type=nonempty,
                         metavar=("FRAME", "LEG1", "LEG2", "LEG3", "LEG4"),
                         help="the boards' serial ports, in this order")
    climber.add_argument("--sensors", metavar="MODULE:FUNCTION", type=nonempty,
                         help="factory(scenario) of the current-proxy/IMU provider of the real "
                              "machine (current_mA(leg, x_m, candidate, level), accel())")
    climber.add_argument("--emulate-boards", action="store_true",
                         help="start five emulated Marlin boards on ptys (and their emulated "
                              "sensors) in this process and drive them over the ptys")
    climber.add_argument("--emulator-rate", type=positive_float, default=1.0,
                         help="emulated boards: time runs this many times faster")
    climber.add_argument("--resume", type=Path, help="continue from a saved climber_state.json")
    tactile = hw.add_argument_group("tactile (tactile_calibration, cable_alignment, "
                                    "grasp_and_lift, connector_pull: sensor board + Robotiq "
                                    "Hand-E [+ F/T sensor, LCM wrist])")
    tactile.add_argument("--tactile-port", type=nonempty,
                         help="serial port of the tactile sensor board")
    tactile.add_argument("--gripper-port", type=nonempty,
                         help="serial port of the Hand-E (Modbus RTU)")
    tactile.add_argument("--calibration", type=Path,
                         help="Hertz calibration table (JSON, from tactile_calibration)")
    tactile.add_argument("--object", type=nonempty, help="the grasped object (e.g. cable_r2)")
    tactile.add_argument("--target-force", type=positive_float,
                         help="grip force target [N] (> 0)")
    tactile.add_argument("--ft-port", type=nonempty,
                         help="serial port of the F/T sensor (line protocol of "
                              "ura.systems.hardware.ft_sensor; needed by tactile_calibration)")
    tactile.add_argument("--wrist-lcm", action="store_true",
                         help="drive the bench wrist over the LCM joint interface at "
                              "--lcm-url (channels TACTILE_WRIST_COMMAND / _STATUS)")
    tactile.add_argument("--emulate-devices", action="store_true",
                         help="start an emulated sensor board, gripper and F/T sensor on "
                              "ptys, coupled through a virtual cable of the application's "
                              "radius (with its calibration), and an emulated wrist on LCM "
                              "memq://")

    models_p = sub.add_parser("models", help="the model registry")
    models_sub = models_p.add_subparsers(dest="models_command", required=True)
    ml = models_sub.add_parser("list", help="list every model")
    ml.add_argument("--json", action="store_true")
    ml.add_argument("--resolve", action="store_true",
                    help="also convert/resolve each model's file (may take a while once)")

    sc = sub.add_parser("scenarios", help="the shipped scenarios")
    sc_sub = sc.add_subparsers(dest="scenarios_command", required=True)
    sl = sc_sub.add_parser("list", help="list the scenarios")
    sl.add_argument("--json", action="store_true")

    rdf = sub.add_parser("rdf", help="Robotic Distance Functions")
    rdf_sub = rdf.add_subparsers(dest="rdf_command", required=True)
    rt = rdf_sub.add_parser("train", help="train (and save) a robot's link SDFs")
    rt.add_argument("--robot", required=True, type=nonempty, help="registry model, e.g. panda")
    rt.add_argument("--order", type=positive_int, default=8,
                    help="Bernstein order N >= 1 (default 8)")
    rt.add_argument("--out", type=Path, help="weights folder (default: models/rdf)")
    rt.add_argument("--json", action="store_true")

    for name, register in _plugin_commands().items():  # ura bench, from ura.benchmarks
        parser.set_defaults(**{f"_handler_{name}": register(sub)})

    emu = sub.add_parser("emulate", help="run an emulated robot on LCM (for `ura hw` without "
                         "hardware)", add_help=False)
    emu.add_argument("emulator_args", nargs=argparse.REMAINDER)
    return parser


def _print_json(obj: Any) -> None:
    sys.stdout.write(json.dumps(obj, indent=2, sort_keys=False, default=str) + "\n")
    sys.stdout.flush()


print_json = _print_json  # for the subcommands that plugins register


def _plugin_commands() -> dict[str, Callable[[Any], Callable[[argparse.Namespace], int]]]:
    """Subcommands other packages register under the ``ura.commands`` entry points: name ->
    register(subparsers) returning the handler (``ura bench`` lives in ura.benchmarks, which
    imports this module; this module never imports it)."""
    from importlib.metadata import entry_points

    return {ep.name: ep.load() for ep in entry_points(group="ura.commands")}


def _use_csv(scenario: Any, path: Path) -> None:
    """``--csv FILE``: the application's production data (its ``csv`` setting)."""
    import dataclasses

    from .errors import InputError

    if "csv" not in {f.name for f in dataclasses.fields(scenario.app)}:
        raise InputError(f"--csv: application '{scenario.application}' reads no production "
                         "data (warehouse_fill does)")
    if not path.is_file():
        raise InputError(f"--csv: no file '{path}'")
    scenario.app = dataclasses.replace(scenario.app, csv=str(path.resolve()))


def _run(args: argparse.Namespace, hardware: bool) -> int:
    from pydrake.geometry import Meshcat

    from .run import RunOutputs, run_scenario
    from .scenario import load_scenario

    check_cache_env()
    check_run_outputs(args)
    scenario = load_scenario(args.scenario)
    if args.csv is not None:
        _use_csv(scenario, args.csv)
    from .scenario_climber import ClimberSpec
    from .scenario_hose import HoseCellSpec
    from .scenario_tactile import TactileSpec

    # the climber's, the tactile bench's and the hose cell's hardware take device arguments
    # of their own
    if hardware and isinstance(scenario.app, ClimberSpec):
        return _climber_hw(args, scenario)
    if hardware and isinstance(scenario.app, TactileSpec):
        return _tactile_hw(args, scenario)
    if hardware and isinstance(scenario.app, HoseCellSpec):
        from .hose.hardware import hw_command

        return hw_command(args, scenario)
    outputs = RunOutputs(html=args.html, log=args.log, plot=args.plot)
    if args.out is not None:
        outputs.html = outputs.html or args.out / f"{scenario.name}.html"
        outputs.log = outputs.log or args.out / f"{scenario.name}.npz"
        outputs.plot = outputs.plot or args.out / f"{scenario.name}.png"
    meshcat = None
    if args.meshcat:
        meshcat = Meshcat()
        log.warning("Meshcat is serving at %s", meshcat.web_url())
        print(f"Meshcat: {meshcat.web_url()}", file=sys.stderr, flush=True)
    summary = run_scenario(
        scenario,
        hardware=hardware,
        lcm=getattr(args, "lcm_url", None),
        meshcat=meshcat,
        outputs=outputs,
        duration=args.duration,
        progress=not args.no_progress,
        realtime_rate=getattr(args, "realtime", None),
    )
    if args.json:
        _print_json(summary)
    else:
        _print_summary(summary)
    if meshcat is not None and args.wait:
        print("Serving Meshcat; press Ctrl-C to stop.", file=sys.stderr)
        try:
            import time

            while True:
                time.sleep(1)
        except KeyboardInterrupt:
            pass
    return 0


def _climber_hw(args: argparse.Namespace, scenario: Any) -> int:
    """``ura hw <climber scenario>``: the sequencer's G-code on five Marlin boards."""
    from .climber import emulated_climber_rig, run_climber_hardware
    from .scenario import ScenarioError

    if args.resume is not None:
        check_resume_file(args.resume)
    emulators = {}
    if args.emulate_boards:
        emulators, sensors = emulated_climber_rig(scenario, args.emulator_rate)
        ports = [emulators[n].port for n in ("frame", "leg1", "leg2", "leg3", "leg4")]
        print("emulated boards: " + ", ".join(f"{n}={e.port}" for n, e in emulators.items()),
              file=sys.stderr)
    else:
        if not args.serial_ports or not args.sensors:
            raise ScenarioError("ura hw (climber): give --serial-ports FRAME LEG1 LEG2 LEG3 LEG4 "
                                "and --sensors MODULE:FUNCTION (the machine's current/IMU "
                                "readout), or --emulate-boards")
        ports, sensors = list(args.serial_ports), load_sensors_factory(args.sensors, scenario)
    try:
        summary = run_climber_hardware(scenario, ports, args.out, sensors=sensors,
                                       resume_from=args.resume)
    finally:
        for e in emulators.values():
            e.close()
    if args.json:
        _print_json(summary)
    else:
        for key in ("done", "levels_climbed", "success_rate", "fault", "final_tilt_deg"):
            print(f"  {key}: {summary.get(key)}", file=sys.stderr)
    return 0 if summary.get("fault") is None else 1


def _tactile_hw(args: argparse.Namespace, scenario: Any) -> int:
    """``ura hw <tactile scenario>``: the application on the sensor board, the Hand-E, the
    F/T sensor and the LCM wrist (or their emulators)."""
    import contextlib

    from ura.systems.hardware.faults import HardwareFault

    from .scenario import ScenarioError
    from .tactile.hardware import run_tactile_hardware

    if args.calibration is not None:
        check_readable_file(args.calibration, "--calibration")
    with contextlib.ExitStack() as stack:
        calibration, lcm, ft_port = args.calibration, None, args.ft_port
        before_start = on_step = bench = None
        if args.emulate_devices:
            from .tactile.emulation import emulated_tactile_bench

            bench = stack.enter_context(emulated_tactile_bench(scenario, args.object))
            tactile_port, gripper_port = bench.tactile_port, bench.gripper_port
            ft_port, lcm = bench.ft_port, bench.lcm
            calibration = calibration or bench.calibration
            before_start, on_step = bench.wrist.publish_status, bench.pump
            print(f"emulated devices: tactile={tactile_port} gripper={gripper_port} "
                  f"ft={ft_port} wrist=LCM memq://", file=sys.stderr)
        else:
            if not (args.tactile_port and args.gripper_port):
                raise ScenarioError(f"ura hw {scenario.application}: give --tactile-port and "
                                    "--gripper-port (+ --calibration TABLE.json for "
                                    "grasp_and_lift, --ft-port for tactile_calibration), or "
                                    "--emulate-devices")
            tactile_port, gripper_port = args.tactile_port, args.gripper_port
            if args.wrist_lcm:
                from pydrake.lcm import DrakeLcm

                lcm = DrakeLcm(args.lcm_url) if args.lcm_url else DrakeLcm()
        try:
            summary = run_tactile_hardware(scenario, tactile_port, gripper_port,
                                           calibration=calibration, object_name=args.object,
                                           target_force=args.target_force, ft_port=ft_port,
                                           lcm=lcm, duration=args.duration,
                                           before_start=before_start, on_step=on_step)
        except HardwareFault as exc:
            print(f"ura: hardware fault: {exc}", file=sys.stderr)
            return 1
        if bench is not None:  # the emulation's ground truth (true cable pose, plug force)
            summary["emulation"] = bench.truth()
    summary.pop("logs", None)
    if args.json:
        _print_json(summary)
    else:
        for key, value in summary.get("metrics", {}).items():
            print(f"  {key}: {value}", file=sys.stderr)
    return 0


def _print_summary(summary: dict[str, Any]) -> None:
    print(f"{summary['scenario']} ({summary['backend']}): simulated "
          f"{summary['simulated_time_s']:.3f} s in {summary['wall_time_s']:.2f} s "
          f"(real-time factor {summary['real_time_factor']:.2f})", file=sys.stderr)
    def show(v: Any) -> str:
        return f"{v:.4g}" if isinstance(v, float) else str(v)

    for name, m in summary["metrics"].items():
        if isinstance(m, dict):
            values = ", ".join(f"{k} {show(v)}" for k, v in m.items()
                               if not isinstance(v, (dict, list)))
        else:
            values = show(m)
        print(f"  {name}: {values}", file=sys.stderr)
    for kind, path in summary["outputs"].items():
        print(f"  wrote {kind}: {path}", file=sys.stderr)


def _models_list(args: argparse.Namespace) -> int:
    from ura import models

    if args.resolve:
        check_cache_env()
    entries = []
    for info in models.list_models():
        entry = info.to_dict()
        if args.resolve:
            entry["path"] = str(info.path())
        entries.append(entry)
    if args.json:
        _print_json({"models": entries})
    else:
        width = max(len(e["name"]) for e in entries)
        for e in entries:
            print(f"{e['name']:<{width}}  {e['kind']:<18} {e['source']:<18} {e['description']}")
    return 0


def _scenarios_list(args: argparse.Namespace) -> int:
    from .scenario import APPLICATION_BACKENDS, list_scenarios, load_scenario

    entries = []
    for name in list_scenarios():
        s = load_scenario(name)
        entries.append({"name": name, "description": s.description, "application": s.application,
                        "backends": list(APPLICATION_BACKENDS[s.application]),
                        "robots": [r.name for r in s.robots], "duration_s": s.duration})
    if args.json:
        _print_json({"scenarios": entries})
    else:
        for e in entries:
            print(f"{e['name']}: {e['description']}")
    return 0


def _rdf(args: argparse.Namespace) -> int:
    from ura.systems.rdf.weights import train_robot

    check_cache_env()
    if args.out is not None:
        check_writable_dir(args.out, "--out")
    stem = train_robot(args.robot, args.order, out_dir=args.out, progress=not args.json)
    if args.json:
        _print_json({"robot": args.robot, "order": args.order, "weights": str(stem)})
    else:
        print(f"wrote {stem}.npz / .json", file=sys.stderr)
    return 0


def _emulate(args: argparse.Namespace) -> int:
    from ura.systems.hardware.emulators import main as emulator_main

    return emulator_main(args.emulator_args, prog="ura emulate")


def _parse(parser: argparse.ArgumentParser, argv: list[str]) -> argparse.Namespace:
    """Parse ``argv``; ``ura [-v] emulate ...`` hands everything after ``emulate`` over as is
    (argparse's REMAINDER would stop at a leading option such as ``--duration``)."""
    i = 0
    while i < len(argv) and argv[i] in ("-v", "--verbose"):
        i += 1
    if i < len(argv) and argv[i] == "emulate":
        args = parser.parse_args([*argv[:i], "emulate"])
        args.emulator_args = argv[i + 1:]
        return args
    return parser.parse_args(argv)


def _headless_plots() -> None:
    """The one place the matplotlib backend is chosen: ``ura`` writes PNGs and never opens a
    window (library users keep whatever backend their session has)."""
    import matplotlib

    matplotlib.use("Agg")


def main(argv: list[str] | None = None) -> int:
    """Run ``ura``; returns the exit status (2: bad input, with one message on stderr).

    Errors in the user's input (USER_ERRORS: arguments, files, scenario values, model names,
    hardware ports) print ``ura: error: ...``; anything else is a bug and keeps its traceback.
    """
    parser = build_parser()
    args = _parse(parser, sys.argv[1:] if argv is None else list(argv))
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING,
                        stream=sys.stderr, format="%(levelname)s %(name)s: %(message)s")
    from .errors import InputError, user_errors

    _headless_plots()
    try:
        if args.command == "sim":
            return _run(args, hardware=False)
        if args.command == "hw":
            return _run(args, hardware=True)
        if args.command == "models":
            return _models_list(args)
        if args.command == "scenarios":
            return _scenarios_list(args)
        handler = getattr(args, f"_handler_{args.command}", None)
        if handler is not None:
            return handler(args)
        if args.command == "rdf":
            return _rdf(args)
        if args.command == "emulate":
            return _emulate(args)
    except InputError as exc:  # (before user_errors(), which imports the model registry)
        print(f"ura: error: {exc}", file=sys.stderr)
        return 2
    except user_errors() as exc:
        print(f"ura: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("ura: interrupted", file=sys.stderr)
        return 130
    parser.error(f"unknown command {args.command}")
    return 2


if __name__ == "__main__":
    sys.exit(main())
