"""Application section of the hose inspection cell scenarios (thesis Sec. 1.3).

Plain dataclasses (loaded by ``pydrake.common.yaml.yaml_load_typed`` as the scenario's ``app``
section); no ``from __future__ import annotations``: Drake's loader needs real type objects.
Units SI unless the name says otherwise (``_mm``). The cell's frames (Sigma_EL, Sigma_SP,
Sigma_NoGo, the cutter and the microscope) are positions [m] in the cell frame
(x = insertion axis of the blocks, z up); :func:`layout_of` turns them into a
``ura.systems.hose.cell.CellLayout``.
"""

import dataclasses as dc
import math
import typing


def _v(*xyz: float) -> typing.Any:
    return dc.field(default_factory=lambda: list(xyz))


@dc.dataclass
class HoseCellSpec:
    """Settings shared by the hose applications (module docstring)."""

    seed: int = 0
    # Spiral search: seeded trials per countersink diameter, the diameters [mm], the bound of
    # the seeded lateral placement error [mm] (uniform in a disc: hose tip in the grasp + block
    # placement, assumed), the searched radius [mm] (spiral points beyond it: exhausted).
    trials: int = 50
    diameters_mm: list[float] = dc.field(default_factory=lambda: [10.0, 5.0])
    placement_error_mm: float = 8.0
    search_radius_mm: float = 12.0
    # Thresholds (Sec. 1.3.5): contact C_It [mm], centring validation s_st [mm], Go/No-Go
    # depth s_t [mm]; insertion speed [m/s]; standoff before the face [mm].
    C_It_mm: float = 0.04
    s_st_mm: float = 20.0
    s_t_mm: float = 40.0
    insert_speed: float = 0.04
    standoff_mm: float = 2.0
    # Tactile board noise [V] (TaxelArrayParams.noise_std); clamp force per finger [N].
    noise_std: float = 0.003
    clamp_force: float = 5.0
    # Hose (medical PVC, assumed): nominal inner diameter and tolerance [mm], outer diameter
    # [mm], Young's modulus [Pa], Poisson's ratio, pin friction; the Go pin [mm] (0 = guard-
    # banded from the model's dead band, gonogo.gauge_pins), the No-Go pin [mm] (0 = upper
    # limit).
    nominal_id_mm: float = 1.6
    tolerance_mm: float = 0.05
    outer_diameter_mm: float = 2.6
    hose_E: float = 12.0e6
    hose_nu: float = 0.45
    mu_pin: float = 0.35
    go_pin_mm: float = 0.0
    nogo_pin_mm: float = 0.0
    # Go/No-Go batch: tests per kind for the Fig. 1.22 statistics (nominal hoses), hoses of
    # the seeded confusion batch and its class shares (the rest in tolerance). In-tolerance
    # hoses are uniform over the whole band [lower, upper] (so the band's edges, where the
    # tactile test is blind, are sampled as often as its middle); undersized / oversized ones
    # uniform over [lower - out_band, lower) / (upper, upper + out_band] [mm].
    fig_tests: int = 10
    batch: int = 30
    undersize_share: float = 0.3
    oversize_share: float = 0.3
    out_band_mm: float = 0.1
    # Workflow (hose_qc_cell): branches, hoses run side by side (seeded diameters and block
    # placement errors), injected failure ("" none, "spiral_exhausted", "gonogo_ambiguous",
    # "cutter_fault", "focus_not_reached", "pick_failed") for the failure-path runs.
    gonogo: bool = True
    cut_and_inspect: bool = False
    hoses: int = 3
    inject: str = ""
    # Cut and inspect: hose-section kinds under the microscope (ura.systems.hose
    # .microscope_models.KINDS), one hose each; the microscope's focus point relative to the hose
    # tip at the workflow's microscope pose [mm] (cell frame: + x = beyond the focus).
    section_kinds: list[str] = dc.field(
        default_factory=lambda: ["double", "single", "single_burr"])
    focus_offset_mm: list[float] = _v(27.0, 0.6, -0.4)
    # Frames [m] (cell frame).
    collector: list[float] = _v(-0.30, 0.20, 0.05)
    support_release: list[float] = _v(-0.15, 0.25, 0.10)
    support_stop: list[float] = _v(-0.15, 0.20, 0.06)
    support_angle_deg: float = 30.0
    go_block: list[float] = _v(0.10, 0.00, 0.10)
    nogo_block: list[float] = _v(0.10, 0.06, 0.10)
    search_d10_block: list[float] = _v(0.10, -0.06, 0.10)
    search_d5_block: list[float] = _v(0.10, -0.12, 0.10)
    cutter_block: list[float] = _v(0.10, 0.20, 0.10)
    microscope: list[float] = _v(0.00, 0.35, 0.12)
    accept_bin: list[float] = _v(-0.30, -0.20, 0.08)
    reject_bin: list[float] = _v(-0.30, -0.30, 0.08)
    home: list[float] = _v(-0.10, 0.00, 0.20)

    def check(self, scenario: typing.Any) -> list[str]:
        errors = []
        positive = ("C_It_mm", "s_st_mm", "s_t_mm", "insert_speed", "standoff_mm",
                    "clamp_force", "nominal_id_mm", "tolerance_mm", "outer_diameter_mm",
                    "hose_E", "mu_pin", "search_radius_mm", "out_band_mm")
        for name in positive:
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                errors.append(f"app.{name}: must be > 0, got {v!r}")
        for name in ("trials", "fig_tests", "batch", "hoses"):
            if getattr(self, name) < 1:
                errors.append(f"app.{name}: must be >= 1, got {getattr(self, name)!r}")
        if not self.diameters_mm or any(not (0 < d <= 20) for d in self.diameters_mm):
            errors.append(f"app.diameters_mm: need countersink diameters in (0, 20] mm, got "
                          f"{self.diameters_mm}")
        if not self.placement_error_mm >= 0:
            errors.append(f"app.placement_error_mm: must be >= 0, got {self.placement_error_mm}")
        if self.outer_diameter_mm <= self.nominal_id_mm + self.tolerance_mm:
            errors.append("app.outer_diameter_mm: must exceed the largest inner diameter")
        if not (0 <= self.undersize_share and 0 <= self.oversize_share
                and self.undersize_share + self.oversize_share <= 1):
            errors.append("app.undersize_share / oversize_share: need shares in [0, 1] with "
                          "sum <= 1")
        if self.inject not in INJECTIONS:
            errors.append(f"app.inject: {self.inject!r} is not one of {list(INJECTIONS)}")
        if not (self.gonogo or self.cut_and_inspect):
            errors.append("app.gonogo / cut_and_inspect: enable at least one branch")
        for name in FRAMES:
            v = getattr(self, name)
            if len(v) != 3 or not all(math.isfinite(c) for c in v):
                errors.append(f"app.{name}: a frame position needs 3 finite values [m], got "
                              f"{v}")
        return errors


FRAMES = ("collector", "support_release", "support_stop", "go_block", "nogo_block",
          "search_d10_block", "search_d5_block", "cutter_block", "microscope", "accept_bin",
          "reject_bin", "home")
INJECTIONS = ("", "spiral_exhausted", "gonogo_ambiguous", "cutter_fault", "focus_not_reached",
              "pick_failed")


@dc.dataclass
class HoseSpiralSearch(HoseCellSpec):
    """Application ``hose_spiral_search``: blind spiral search, D = 10 and 5 mm (Fig. 1.21)."""

    NAME: typing.ClassVar[str] = "hose_spiral_search"
    BUILDER: typing.ClassVar[str] = "ura.diagrams.hose.search:build_spiral_search_diagram"
    BACKENDS: typing.ClassVar[tuple[str, ...]] = ("sim",)


@dc.dataclass
class HoseGoNoGo(HoseCellSpec):
    """Application ``hose_go_nogo``: Go/No-Go tests, Fig. 1.22 and the confusion matrix."""

    NAME: typing.ClassVar[str] = "hose_go_nogo"
    BUILDER: typing.ClassVar[str] = "ura.diagrams.hose.gonogo:build_go_nogo_diagram"
    # hw: one Go test on the tactile station's device ports (diagrams/hose/hardware.py)
    BACKENDS: typing.ClassVar[tuple[str, ...]] = ("sim", "hw")


@dc.dataclass
class HoseQcCell(HoseCellSpec):
    """Application ``hose_qc_cell``: the whole Fig. 1.16 workflow, one state machine."""

    NAME: typing.ClassVar[str] = "hose_qc_cell"
    BUILDER: typing.ClassVar[str] = "ura.diagrams.hose.qc_cell:build_qc_cell_diagram"
    BACKENDS: typing.ClassVar[tuple[str, ...]] = ("sim",)


@dc.dataclass
class HoseCutAndInspect(HoseCellSpec):
    """Application ``hose_cut_and_inspect``: cut, centre and focus under the microscope."""

    NAME: typing.ClassVar[str] = "hose_cut_and_inspect"
    BUILDER: typing.ClassVar[str] = "ura.diagrams.hose.inspect:build_cut_and_inspect_diagram"
    BACKENDS: typing.ClassVar[tuple[str, ...]] = ("sim",)


HOSE_APP_TYPES = (HoseSpiralSearch, HoseGoNoGo, HoseQcCell, HoseCutAndInspect)


def layout_of(spec: HoseCellSpec, go_pin: float, nogo_pin: float) -> typing.Any:
    """The ``CellLayout`` of the spec's frames with the given pin diameters [m]."""
    from ura.systems.hose.cell import BlockSpec, CellLayout

    t = tuple
    blocks = {
        "go_d10": BlockSpec(t(spec.go_block), 0.010, pin=go_pin),
        "nogo_d10": BlockSpec(t(spec.nogo_block), 0.010, pin=nogo_pin),
        "search_d10": BlockSpec(t(spec.search_d10_block), 0.010),
        "search_d5": BlockSpec(t(spec.search_d5_block), 0.005),
        "cutter": BlockSpec(t(spec.cutter_block), 0.010, depth=0.08),
    }
    return CellLayout(t(spec.collector), t(spec.support_release), t(spec.support_stop),
                      math.radians(spec.support_angle_deg), blocks, t(spec.microscope),
                      t(spec.accept_bin), t(spec.reject_bin), t(spec.home))
