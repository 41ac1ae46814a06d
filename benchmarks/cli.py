"""``ura bench``: the benchmarks' subcommand, registered with the ``ura`` CLI through the
``ura.commands`` entry point (pyproject.toml), so that ``benchmarks/`` imports ``diagrams/`` and
never the reverse. Importing this module is cheap: a benchmark's module loads when it runs.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

from ura.diagrams.cli import nonempty, print_json
from ura.diagrams.cli_validate import check_cache_env
from ura.diagrams.errors import InputError

from . import BENCHMARKS, run_benchmark


def register(sub: argparse._SubParsersAction) -> Callable[[argparse.Namespace], int]:
    """Add ``ura bench NAME [--json] [--quick]`` to the CLI; returns its handler."""
    bench = sub.add_parser("bench", help="run a benchmark")
    bench.add_argument("name", nargs="?", type=nonempty, help="benchmark name (omit to list them)")
    bench.add_argument("--json", action="store_true")
    bench.add_argument("--quick", action="store_true", help="shorter run (for smoke tests)")
    bench.add_argument("--tables", action="store_true",
                       help="rdf only: thesis Tables 3.6 and 3.7 instead of the timing run")
    return run


def run(args: argparse.Namespace) -> int:
    """List the benchmarks (no name) or run one, printing its result (JSON with ``--json``)."""
    if args.name is not None and args.name not in BENCHMARKS:
        raise InputError(f"unknown benchmark '{args.name}'; known: "
                         f"{', '.join(sorted(BENCHMARKS))}")
    if not args.name:
        if args.json:
            print_json({"benchmarks": sorted(BENCHMARKS)})
        else:
            print("\n".join(sorted(BENCHMARKS)))
        return 0
    if getattr(args, "tables", False) and args.name != "rdf":
        raise InputError("--tables is an option of `ura bench rdf` only")
    check_cache_env()
    options = {"tables": True} if getattr(args, "tables", False) else {}
    result = run_benchmark(args.name, quick=args.quick, **options)
    if args.json:
        print_json(result)
    else:
        for key, value in result.items():
            print(f"{key}: {value}")
    return 0
