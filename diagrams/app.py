"""What every application diagram hands the runner: the diagram, its station, its loggers,
and how to turn the logged signals into metrics and figures."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, OutputPort
from pydrake.systems.primitives import VectorLogSink

from .station_protocol import StationProtocol

Logs = dict[str, np.ndarray]


@dataclass
class AppDiagram:
    """A built application diagram and the handles a runner needs.

    metrics(data) -> JSON-ready dict; plot(path, data, title) writes a PNG. ``data`` is what
    :func:`collect_logs` returns.
    """

    diagram: Diagram
    station: StationProtocol
    controllers: dict[str, object] = field(default_factory=dict)
    loggers: dict[str, VectorLogSink] = field(default_factory=dict)
    metrics: Callable[[Logs], dict[str, Any]] = lambda data: {}
    plot: Callable[[Path, Logs, str], Path] | None = None
    extras: dict[str, Any] = field(default_factory=dict)
    # An application too large for one diagram runs as consecutive batches of diagrams of the
    # same shape (e.g. 160 grasp cells: Drake's direct-feedthrough analysis of one plant with
    # n cells grows ~n^4 at Build): this AppDiagram is batch 0, ``build_batch(b)`` builds batch
    # b = 1 .. batches - 1 (without a visualizer). Every batch logs under its own keys (and
    # "time"); the runner merges the logs (:func:`merge_logs`) before ``metrics`` / ``plot``,
    # which therefore see the whole run.
    batches: int = 1
    build_batch: Callable[[int], AppDiagram] | None = None


def add_logger(builder: DiagramBuilder, port: OutputPort, name: str,
               period: float) -> VectorLogSink:
    """A VectorLogSink named ``log.<name>`` sampling ``port`` every ``period`` [s]."""
    sink = builder.AddNamedSystem(f"log.{name}", VectorLogSink(port.size(), period))
    builder.Connect(port, sink.get_input_port())
    return sink


def collect_logs(app: AppDiagram, root_context: Context) -> Logs:
    """All logged signals on a common time base: {"time": (T,), "<name>": (T, n)}."""
    data: Logs = {}
    times = None
    for key, sink in app.loggers.items():
        entry = sink.FindLog(root_context)
        t, x = entry.sample_times(), entry.data().T
        times = t if times is None else times[: min(len(times), len(t))]
        data[key] = x
    count = 0 if times is None else len(times)
    data = {key: value[:count] for key, value in data.items()}
    data["time"] = times if times is not None else np.zeros(0)
    return data


def merge_logs(parts: list[Logs]) -> Logs:
    """The logs of consecutive batches (:attr:`AppDiagram.batches`) as one: every key once
    (a key logged by two batches is a builder error), on the common time base of the batches
    (they simulate the same span with the same log period, so their times agree; the shortest
    one bounds the merge, as in :func:`collect_logs`)."""
    if len(parts) == 1:
        return parts[0]
    count = min(len(p["time"]) for p in parts)
    merged: Logs = {"time": parts[0]["time"][:count]}
    for part in parts:
        for key, value in part.items():
            if key == "time":
                continue
            if key in merged:
                raise ValueError(f"merge_logs: '{key}' is logged by two batches")
            merged[key] = value[:count]
    return merged
