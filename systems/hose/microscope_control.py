"""Algorithms 1 (centring) and 2 (autofocus) of thesis Sec. 1.3.4 as Drake LeafSystems.

Both read the microscope's ``color_image`` (ImageRgba8U) once per ``period`` [s] (the time the
arm needs to make the last correction and settle) and output a Cartesian correction of the hose
in the microscope camera frame C (X_C right = image +i, Y_C down = image +j, Z_C along the
optical axis, away from the camera):

* ``p_C`` (3,) [m]: the correction accumulated since the system was enabled: the arm's target is
  the hose pose at enable time translated by ``p_C`` (expressed in C), a pose offset;
* ``dp_C`` (3,) [m]: the last increment (zero when not iterating);
* ``status`` (1,): :data:`IDLE` 0, :data:`ITERATING` 1, :data:`CONVERGED` 2, :data:`FAILED` 3;
* ``metric`` (1,): D_c [px] (centring) or the last F_c (autofocus);
* ``iterations`` (1,): robot moves made since the start.

Input ``enable`` (1,) (unconnected: enabled): > 0.5 runs the algorithm; -0.5 .. 0.5 freezes
it (status and ``p_C`` held, ``dp_C`` = 0: the other loop runs on top of this correction);
< -0.5 resets it (IDLE, ``p_C`` = 0: the next hose). A rising edge (not enabled -> enabled)
restarts it from ``p_C`` = 0, as does the first enabled tick: the caller has absorbed any
earlier correction into the arm's pose by then. State: abstract (a dataclass, copied on update).

Algorithm 1 (:class:`MicroscopeCentring`): mask (Eq. 1.11), centroid (Eq. 1.12-1.13),
D_c = |Delta| (Eq. 1.14); D_c <= epsilon -> CONVERGED; else dp_C = -k_p Delta (Eq. 1.15); FAILED
when no hose is in the image or after ``max_iterations`` moves.

Algorithm 2 (:class:`MicroscopeAutofocus`): F_c = Var(L) (Eq. 1.16); F_c >= T_f -> CONVERGED
(kept where that frame was taken: the thesis's loop would move once more after the frame that
passes T_f, which would leave the focused pose; its result image is that frame). Otherwise, with
F_p the previous frame's F and d the search direction (initially closer, -Z_C: the thesis's
"z = z + dz" with z towards the microscope): F_c > F_p -> move d dz; else reverse d, dz = alpha dz
and move d dz; F_p = F_c. FAILED when dz < ``dz_min`` or after ``max_iterations`` moves.

The thesis's pseudo-code read literally (``literal=True``) never reverses: a worse frame only
undoes the last step ("move further") and halves it, and the next better frame moves closer
again, so it only refines on the near side of the best frame and misses a focus lying between
the best frame and the one before it (measured on the simulated single-lumen section: from
25.5 mm beyond the focus it ends 4.5 mm short of it with F_c ~ 300 < T_f after 19 moves, where
the default reaches F_c = 408 in 7; from 24.5 or 34.5 mm both succeed). The default reverses
the direction on a worse frame (the usual step-halving hill climb), which "adapts the step when
the improvement decreases" as the text says, and converges from either side.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import Context, LeafSystem, State
from pydrake.systems.sensors import ImageRgba8U

from .vision import (
    I_MAX,
    I_MIN,
    centring_correction,
    focus_measure,
    mask_centroid,
    rgb_threshold_mask,
)

IDLE, ITERATING, CONVERGED, FAILED = range(4)
STATUS_NAMES = ("idle", "iterating", "converged", "failed")


@dataclass(frozen=True)
class CentringParams:
    """Algorithm 1: epsilon [px] (thesis 10), k_p [m/px] (default 0.8 x the 7.8 um/px of the
    simulated microscope at focus: a contraction of the offset per move), Eq. 1.11 bounds."""

    epsilon_px: float = 10.0
    k_p: float = 0.8 * 0.0050 / 640
    max_iterations: int = 25
    period: float = 0.5
    i_min: tuple[int, int, int] = I_MIN
    i_max: tuple[int, int, int] = I_MAX


@dataclass(frozen=True)
class AutofocusParams:
    """Algorithm 2: T_f (thesis 400), alpha (0.5), dz [m] (10 mm), stop rules."""

    t_f: float = 400.0
    alpha: float = 0.5
    dz: float = 0.010
    dz_min: float = 5e-5
    max_iterations: int = 40
    period: float = 0.5
    literal: bool = False  # the pseudo-code without direction reversal (module docstring)


@dataclass
class _LoopState:
    status: int = IDLE
    iteration: int = 0  # robot moves made
    p_C: np.ndarray = field(default_factory=lambda: np.zeros(3))
    dp_C: np.ndarray = field(default_factory=lambda: np.zeros(3))
    metric: float = math.nan
    f_prev: float = -math.inf  # Algorithm 2's F_p
    dz: float = 0.0
    direction: float = -1.0  # Algorithm 2's search direction along Z_C (-1: closer)
    reason: str = ""
    enabled: bool = False  # the enable input at the last tick (rising-edge detection)
    history: tuple[float, ...] = ()  # the metric at each frame


class _VisionLoop(LeafSystem):
    """Ports and state common to both algorithms (module docstring)."""

    def __init__(self, period: float, width: int, height: int) -> None:
        super().__init__()
        self._img = self.DeclareAbstractInputPort("color_image", AbstractValue.Make(
            ImageRgba8U(width, height)))
        self._en = self.DeclareVectorInputPort("enable", 1)
        self.DeclareAbstractState(AbstractValue.Make(_LoopState()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(float(period), 0.0, self._update)
        dep = {self.all_state_ticket()}
        self.DeclareVectorOutputPort("p_C", 3, lambda c, o: o.SetFromVector(
            self.loop_state(c).p_C), prerequisites_of_calc=dep)
        self.DeclareVectorOutputPort("dp_C", 3, lambda c, o: o.SetFromVector(
            self.loop_state(c).dp_C), prerequisites_of_calc=dep)
        self.DeclareVectorOutputPort("status", 1, lambda c, o: o.SetFromVector(
            [float(self.loop_state(c).status)]), prerequisites_of_calc=dep)
        self.DeclareVectorOutputPort("metric", 1, lambda c, o: o.SetFromVector(
            [self.loop_state(c).metric]), prerequisites_of_calc=dep)
        self.DeclareVectorOutputPort("iterations", 1, lambda c, o: o.SetFromVector(
            [float(self.loop_state(c).iteration)]), prerequisites_of_calc=dep)

    def loop_state(self, context: Context) -> _LoopState:
        """The algorithm's state: status, iteration, p_C, metric, history, reason."""
        return context.get_abstract_state(0).get_value()

    def _enabled(self, context: Context) -> bool:
        return not self._en.HasValue(context) or float(self._en.Eval(context)[0]) > 0.5

    def _update(self, context: Context, state: State) -> None:
        s = copy.deepcopy(self.loop_state(context))
        s.dp_C = np.zeros(3)
        if self._en.HasValue(context) and float(self._en.Eval(context)[0]) < -0.5:
            state.get_mutable_abstract_state(0).set_value(self._reset())
            return
        enabled = self._enabled(context)
        if enabled and (s.status == IDLE or not s.enabled):
            s = self._reset()
            s.status = ITERATING
        s.enabled = enabled
        if enabled and s.status == ITERATING:
            rgb = np.asarray(self._img.Eval(context).data)[:, :, :3]
            self._step(s, rgb)
        state.get_mutable_abstract_state(0).set_value(s)

    def _reset(self) -> _LoopState:
        return _LoopState()

    def _step(self, s: _LoopState, rgb: np.ndarray) -> None:
        raise NotImplementedError


class MicroscopeCentring(_VisionLoop):
    """Algorithm 1, microscope tube centring (module docstring; Eq. 1.11-1.15).

    Input ``color_image``, ``enable``; outputs ``p_C``, ``dp_C`` (x, y; z = 0), ``status``,
    ``metric`` = D_c [px].
    """

    def __init__(self, params: CentringParams | None = None, width: int = 640,
                 height: int = 480) -> None:
        self.params = CentringParams() if params is None else params
        super().__init__(self.params.period, width, height)

    def _step(self, s: _LoopState, rgb: np.ndarray) -> None:
        p = self.params
        c = mask_centroid(rgb_threshold_mask(rgb, p.i_min, p.i_max))
        if c is None:
            s.status, s.reason = FAILED, "centring: no hose pixels in the image (Eq. 1.11 mask)"
            return
        dp, d_c = centring_correction(c, rgb.shape, p.k_p)
        s.metric, s.history = d_c, (*s.history, d_c)
        if d_c <= p.epsilon_px:
            s.status = CONVERGED
            s.reason = f"centred: D_c = {d_c:.1f} px <= {p.epsilon_px:g} px after " \
                       f"{s.iteration} moves"
            return
        if s.iteration >= p.max_iterations:
            s.status = FAILED
            s.reason = f"centring: D_c = {d_c:.1f} px after {s.iteration} moves"
            return
        s.dp_C = dp
        s.p_C = s.p_C + dp
        s.iteration += 1


class MicroscopeAutofocus(_VisionLoop):
    """Algorithm 2, Laplacian-based autofocus (module docstring; Eq. 1.16).

    Input ``color_image``, ``enable``; outputs ``p_C``, ``dp_C`` (z only), ``status``,
    ``metric`` = F_c.
    """

    def __init__(self, params: AutofocusParams | None = None, width: int = 640,
                 height: int = 480) -> None:
        self.params = AutofocusParams() if params is None else params
        super().__init__(self.params.period, width, height)

    def _reset(self) -> _LoopState:
        return _LoopState(dz=self.params.dz)

    def _step(self, s: _LoopState, rgb: np.ndarray) -> None:
        p = self.params
        f_c = focus_measure(rgb)
        s.metric, s.history = f_c, (*s.history, f_c)
        if f_c >= p.t_f:
            s.status = CONVERGED
            s.reason = f"focused: F_c = {f_c:.2f} >= T_f = {p.t_f:g} after {s.iteration} moves"
            return
        if s.iteration >= p.max_iterations or s.dz < p.dz_min:
            s.status = FAILED
            s.reason = (f"focus not reached: F_c = {f_c:.2f} < T_f = {p.t_f:g} after "
                        f"{s.iteration} moves (step {s.dz * 1e3:.3f} mm)")
            return
        if p.literal:
            if f_c > s.f_prev:
                dz = -s.dz  # closer to the microscope
            else:
                dz = s.dz  # further, then a smaller step
                s.dz *= p.alpha
        else:
            if not f_c > s.f_prev:
                s.direction, s.dz = -s.direction, s.dz * p.alpha
            dz = s.direction * s.dz
        s.f_prev = f_c
        s.dp_C = np.array([0.0, 0.0, dz])
        s.p_C = s.p_C + s.dp_C
        s.iteration += 1


__all__ = ["CONVERGED", "FAILED", "IDLE", "ITERATING", "STATUS_NAMES", "AutofocusParams",
           "CentringParams", "MicroscopeAutofocus", "MicroscopeCentring"]
