"""URA benchmarks (``ura bench NAME --json``).

Each benchmark reports ratios against a baseline measured in the same run, so results from
different machines can be compared; absolute times are reported too, for context. Modules are
imported on first use.
"""

from __future__ import annotations

import importlib
from typing import Any

# benchmark name -> module with run(quick: bool) -> dict
BENCHMARKS: dict[str, str] = {
    "station": "ura.benchmarks.station",
    "tp": "ura.benchmarks.tp",
    "tactile": "ura.benchmarks.tactile",
    "rdf": "ura.benchmarks.rdf",
    "ca": "ura.benchmarks.ca",
    "climber": "ura.benchmarks.climber",
    "capmap": "ura.benchmarks.capmap",
    "clips": "ura.benchmarks.clips",
    "real2sim": "ura.benchmarks.real2sim",
    "dlo": "ura.benchmarks.dlo",
}


def run_benchmark(name: str, quick: bool = False, **options: Any) -> dict[str, Any]:
    """Run benchmark ``name`` (``options``: its own keyword arguments, e.g. rdf's
    ``tables``); raises KeyError listing the known benchmarks."""
    if name not in BENCHMARKS:
        raise KeyError(f"unknown benchmark '{name}'; known: {sorted(BENCHMARKS)}")
    result = importlib.import_module(BENCHMARKS[name]).run(quick=quick, **options)
    result.setdefault("benchmark", name)
    return result
