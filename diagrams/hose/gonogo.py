"""``hose_go_nogo``: Go/No-Go inner-diameter tests (Sec. 1.3.3, Eq. 1.8-1.9, Fig. 1.22).

Two parts, one cell per test (``common.add_hose_cell``), every test a
``ura.systems.hose.gonogo.GoNoGoController`` insertion from the aligned start (the thesis'
nominal conditions: the hose tip aligned with the countersunk block, D = 10 mm):

* Fig. 1.22: ``fig_tests`` nominal hoses (inner diameter = nominal), each tested on the Go pin
  (expected: Go, Eq. 1.8) and on the No-Go pin (expected: contact before s_t, Eq. 1.9): mean
  and spread of C_I over the passed tests.
* Confusion: a seeded batch of ``batch`` hoses with known inner diameters (shares of
  undersized / oversized uniform in ``out_band_mm`` beyond the limits, the rest uniform over
  the whole tolerance band: a narrow spread around the nominal would never reach the band's
  edges, where the test is blind, and make the matrix look perfect), each tested on both
  pins; accepted = Go passed on the Go pin and No-Go passed on the No-Go pin
  (``gonogo.verdict``). Rows: in tolerance / out of tolerance; columns: accepted / rejected.
  ``false_go_rate`` = out-of-tolerance hoses accepted, ``false_nogo_rate`` = in-tolerance
  hoses rejected; ``false_go_undersized`` counts the undersized ones accepted.
* ``unresolvable_band_fraction``: the share of the tolerance band the tactile test cannot
  resolve, ``dead band / (upper - lower)`` (the dead band = ``min_detected_interference``):
  with the Go pin guard-banded by it, a hose within the dead band under the upper limit lets
  the No-Go pin (at the upper limit) in unfelt and is rejected; the static estimate of the
  false No-Go rate of a uniform in-tolerance population is this fraction (the simulated
  test feels interferences somewhat below the dead band, so the rejected hoses also sit
  near the lower limit: ``in_tolerance_rejected_mm``).

The pins (``common.pins_of``): No-Go at the upper limit, Go at the lower limit plus the tactile
test's dead band (the smallest interference the indicator feels before s_t, from the contact
model): metrics report both and the dead band.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.lcm import DrakeLcm
from pydrake.systems.framework import DiagramBuilder

from ura.systems.hose.gonogo import (
    DECISION_NAMES,
    GO,
    NOGO,
    GoNoGoController,
    GoNoGoParams,
    confusion,
    min_detected_interference,
    verdict,
)

from ..app import AppDiagram, add_logger
from ..scenario import Scenario, ScenarioError
from .common import (
    HW_MISSING,
    HoseCellStation,
    add_hose_cell,
    gauge_of,
    grasp_of,
    hose_of,
    pins_of,
    probe_of,
    spec_of,
    wire_controller,
)


def hose_batch(spec: Any) -> list[tuple[str, float]]:
    """Seeded (class, inner diameter [m]) of the confusion batch: in tolerance uniform over
    [lower, upper], undersized over [lower - out_band, lower), oversized over
    (upper, upper + out_band] (module docstring)."""
    rng = np.random.default_rng(spec.seed + 7)
    nom, tol, band = spec.nominal_id_mm, spec.tolerance_mm, spec.out_band_mm
    out = []
    for _ in range(spec.batch):
        u = rng.uniform()
        if u < spec.undersize_share:
            out.append(("undersize", (nom - tol - band * (1.0 - rng.uniform())) * 1e-3))
        elif u < spec.undersize_share + spec.oversize_share:
            out.append(("oversize", (nom + tol + band * (1.0 - rng.uniform())) * 1e-3))
        else:
            out.append(("nominal", rng.uniform(nom - tol, nom + tol) * 1e-3))
    return out


def build_go_nogo_diagram(scenario: Scenario, meshcat: Meshcat | None = None,
                          hardware: bool = False, lcm: DrakeLcm | str | None = None, *,
                          hw: Any = None) -> AppDiagram:
    """Fig. 1.22 tests + the confusion batch side by side (module docstring)."""
    if hardware:
        raise ScenarioError(HW_MISSING.format("hose_go_nogo"))
    from ..scenario_hose import layout_of

    spec = spec_of(scenario)
    go_pin, nogo_pin = pins_of(spec)
    layout = layout_of(spec, go_pin, nogo_pin)
    grasp = grasp_of(spec)
    axis = np.array([1.0, 0.0, 0.0])
    q = GoNoGoParams(spec.s_t_mm * 1e-3, probe_of(spec))
    hoses = [("fig", spec.nominal_id_mm * 1e-3)] * spec.fig_tests + hose_batch(spec)
    builder = DiagramBuilder()
    tests: list[dict[str, Any]] = []
    loggers = {}
    for h, (cls, d) in enumerate(hoses):
        hose = hose_of(spec, d)
        for pin, block in (("go", "go_d10"), ("nogo", "nogo_d10")):
            k = len(tests)
            start = (np.asarray(layout.block(block).origin) - axis * grasp.column_length
                     - axis * spec.standoff_mm * 1e-3)
            cell = add_hose_cell(builder, f"test{k}", layout, hose, grasp, seed=spec.seed + k,
                                 noise_std=spec.noise_std, tcp0=start, start_held=True)
            ctrl = builder.AddNamedSystem(f"test{k}.gonogo", GoNoGoController(q, start))
            wire_controller(builder, cell, ctrl)
            p = scenario.log_period
            loggers[f"status_{k}"] = add_logger(builder, ctrl.GetOutputPort("status"),
                                                f"status_{k}", p)
            loggers[f"tcp_{k}"] = add_logger(builder, cell.model.GetOutputPort("tcp_state"),
                                             f"tcp_{k}", p)
            loggers[f"force_{k}"] = add_logger(builder, cell.model.GetOutputPort("axial_force"),
                                               f"force_{k}", p)
            tests.append({"hose": h, "class": cls, "d": d, "pin": pin, "start": start})
    diagram = builder.Build()
    info = {"go_pin": go_pin, "nogo_pin": nogo_pin,
            "dead_band": min_detected_interference(hose_of(spec), gauge_of(spec),
                                                   spec.s_t_mm * 1e-3, spec.C_It_mm * 1e-3)}
    return AppDiagram(diagram, HoseCellStation(diagram), loggers=loggers,  # type: ignore[arg-type]
                      metrics=lambda data: go_nogo_metrics(data, tests, spec, info),
                      plot=lambda path, data, title: plot_go_nogo(Path(path), data, tests,
                                                                  spec, title),
                      extras={"tests": tests, "pins": info})


def _dec(data: dict[str, np.ndarray], k: int) -> np.ndarray:
    return data[f"status_{k}"][-1]


def go_nogo_metrics(data: dict[str, np.ndarray], tests: list[dict[str, Any]], spec: Any,
                    info: dict[str, float]) -> dict[str, Any]:
    """Fig. 1.22 statistics, confusion and rates (module docstring)."""
    if len(data["time"]) == 0:
        return {}
    by_hose: dict[int, dict[str, Any]] = {}
    for k, t in enumerate(tests):
        st = _dec(data, k)
        by_hose.setdefault(t["hose"], {"class": t["class"], "d": t["d"]})[t["pin"]] = st
    fig = {"go": [], "nogo": []}
    truth, acc, per, undecided = [], [], [], 0
    lo = (spec.nominal_id_mm - spec.tolerance_mm) * 1e-3
    hi = (spec.nominal_id_mm + spec.tolerance_mm) * 1e-3
    for h in by_hose.values():
        go, nogo = int(h["go"][0]), int(h["nogo"][0])
        undecided += int(go == 0) + int(nogo == 0)
        v = verdict(go, nogo)
        if h["class"] == "fig":
            if go == GO:
                fig["go"].append(float(h["go"][4]))
            if nogo == NOGO:
                fig["nogo"].append((float(h["nogo"][3]), float(h["nogo"][2])))
            continue
        truth.append(lo - 1e-12 <= h["d"] <= hi + 1e-12)
        acc.append(v == "accept")
        per.append({"class": h["class"], "inner_diameter_mm": round(h["d"] * 1e3, 4),
                    "go_test": DECISION_NAMES[go], "nogo_test": DECISION_NAMES[nogo],
                    "verdict": v, "s_stop_go_mm": round(float(h["go"][2]) * 1e3, 2),
                    "s_stop_nogo_mm": round(float(h["nogo"][2]) * 1e3, 2)})
    out: dict[str, Any] = confusion(np.array(truth), np.array(acc))
    out["trials"] = len(truth)
    out["false_go_undersized"] = int(sum(1 for p, a in zip(per, acc, strict=True)
                                         if a and p["class"] == "undersize"))
    out["undecided_tests"] = undecided
    g = np.asarray(fig["go"]) * 1e3
    n = np.asarray([c for c, _ in fig["nogo"]]) * 1e3
    s = np.asarray([s for _, s in fig["nogo"]]) * 1e3

    def ms(a: np.ndarray) -> list[float]:
        return [float(a.mean()), float(a.std(ddof=1))] if a.size > 1 else [math.nan, math.nan]

    out["fig_1_22"] = {
        "go_tests_passed": int(g.size), "nogo_tests_passed": int(n.size),
        "go_CI_max_mm_mean_std": ms(g), "nogo_CI_at_stop_mm_mean_std": ms(n),
        "nogo_s_at_stop_mm_mean_std": ms(s), "tests_per_kind": spec.fig_tests,
        "C_It_mm": spec.C_It_mm, "s_t_mm": spec.s_t_mm}
    out["go_pin_mm"] = info["go_pin"] * 1e3
    out["nogo_pin_mm"] = info["nogo_pin"] * 1e3
    out["dead_band_interference_mm"] = info["dead_band"] * 1e3
    out["unresolvable_band_fraction"] = min(1.0, info["dead_band"] / (hi - lo))
    # where the false No-Go fall in the band (the static dead band is a bound, the dynamic
    # test feels somewhat smaller interferences: compare with the per-hose rows)
    out["in_tolerance_rejected_mm"] = sorted(
        p["inner_diameter_mm"] for p, ok, a in zip(per, truth, acc, strict=True)
        if ok and not a)
    out["per_hose"] = per
    return out


def plot_go_nogo(path: Path, data: dict[str, np.ndarray], tests: list[dict[str, Any]],
                 spec: Any, title: str) -> Path:
    """Fig. 1.22-like: C_I vs insertion depth (mean +- std of the nominal Go and No-Go tests),
    the confusion matrix of the batch."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(15, 4.5))
    grid = np.linspace(0.0, spec.s_t_mm + 1.0, 84)
    for j, pin in enumerate(("go", "nogo")):
        curves = []
        for k, t in enumerate(tests):
            if t["class"] != "fig" or t["pin"] != pin:
                continue
            st = data[f"status_{k}"]
            s = (data[f"tcp_{k}"][:, 0] - t["start"][0]) * 1e3
            ins = st[:, 1] == 2  # probe INSERT phase
            if ins.sum() < 2:
                continue
            ci = np.interp(grid, s[ins], st[ins, 3] * 1e3, right=np.nan)
            curves.append(ci)
        a = ax[j]
        if curves:
            C = np.asarray(curves)
            m, sd = np.nanmean(C, axis=0), np.nanstd(C, axis=0)
            a.plot(grid, m, color="C0", label=f"mean C_I ({len(curves)} tests)")
            a.fill_between(grid, m - sd, m + sd, color="C0", alpha=0.3, label="+- 1 std")
        a.axhline(spec.C_It_mm, color="r", ls="--", label="C_It = 0.04 mm")
        a.axvline(spec.s_t_mm, color="k", ls=":", label="s_t = 40 mm")
        a.set_xlabel("insertion s [mm]")
        a.set_ylabel("C_I [mm]")
        a.set_title(("Go pin (Eq. 1.8)" if pin == "go" else "No-Go pin (Eq. 1.9)")
                    + ", nominal hoses")
        a.legend(fontsize=8)
    met = go_nogo_metrics(data, tests, spec, {"go_pin": math.nan, "nogo_pin": math.nan,
                                              "dead_band": math.nan})
    M = np.asarray(met.get("confusion", [[0, 0], [0, 0]]))
    ax[2].imshow(M, cmap="Blues")
    for i in range(2):
        for j in range(2):
            ax[2].text(j, i, str(M[i, j]), ha="center", va="center", fontsize=14)
    ax[2].set_xticks([0, 1], ["accepted", "rejected"])
    ax[2].set_yticks([0, 1], ["in tolerance", "out of tolerance"])
    ax[2].set_title(fontsize=9, label=f"batch of {met.get('trials', 0)} hoses: false Go "
                    f"{met.get('false_go_rate', 0):.2f}, false No-Go "
                    f"{met.get('false_nogo_rate', 0):.2f}")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


__all__ = ["build_go_nogo_diagram", "go_nogo_metrics", "hose_batch"]
