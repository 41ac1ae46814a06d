"""Anchor insertion: the Bayesian search (Sec. 2.6, Eq. 2.7) over the insertion model of
:mod:`.insertion_model` (the current proxy, the search space; its names are re-exported here).

Search coordinates of one leg: ``(y, z)`` [m] = the plug's offset from the leg's nominal target
pose Sigma_target, in the hole frame H of :mod:`structure` (``y`` radial = ``y_H``, ``z`` up);
the search space is +-30 mm radial and +-10 mm vertical ("depth (Z)" in Sec. 2.7.1) on a
0.5 mm grid (:class:`SearchSpace`). ``x`` is the axial insertion (the horizontal actuator).

Cost (Eq. 2.7, minimised here; the thesis maximises ``J_BO = -(...)``)::

    J = G_x e_x + G_yz e_yz + G_f e_f
    e_x  = x_d - x            axial error [mm]: target depth minus depth reached
    e_yz = |(y, z) - (y_d, z_d)|   radial misalignment from the nominal target [mm]
    e_f  = max(0, f - f_d)    force (current-proxy) excess [mA] over f_d = 150 mA

with an attempt whose peak passes the critical limit discarded and given ``penalty``.

:class:`AnchorSearch`: a Gaussian process (scikit-optimize's ``Optimizer`` holding skopt's
``GaussianProcessRegressor``, Matern 5/2 + white noise, the kernel ``base_estimator="GP"``
builds) with Expected Improvement over the integer grid of the search space. What differs from
a plain ``Optimizer(base_estimator="GP", acq_func="EI").ask()`` loop, and why:

* the GP models the cost's residual from a prior mean over the grid (skopt has no prior mean,
  so the residual is what is told). Level 1: a wall contact everywhere plus ``G_yz e_yz``, so
  the search starts at the nominal target and spreads out from it instead of visiting the
  corners of the space first. Next levels: the previous level's posterior mean, moved by the
  expected layer offset (:func:`expected_layer_shift`), so the first attempt is the previous
  success (moved) and the learned landscape steers the next ones. With an informed prior the
  residual's amplitude is smaller (``warm_amplitude``): far, unexplored points stop looking
  attractive.
* EI is maximised exactly over every untried grid point (4961 of them) with the best cost of
  this level as the incumbent; skopt's ``ask()`` samples the space at random and may repeat
  a point. ``SearchConfig.acquisition="skopt"`` keeps skopt's own ask, for comparison.
* the kernel length scales are fixed at the hole's scale (6 mm) rather than fitted from the
  handful of points a search has (``fit_kernel=True`` fits them by marginal likelihood).

Pure numpy/scipy/scikit-optimize, no Drake.
"""

from __future__ import annotations

import contextlib
import math
import warnings
from dataclasses import asdict, dataclass, field

import numpy as np

from .insertion_model import (
    AttemptResult,
    CurrentModel,
    HoleNotFound,
    InsertionModel,
    InsertionTarget,
    SearchSpace,
    expected_layer_shift,
    leg_insertion_models,
    sample_placement,
    success_region,
)


def _one_thread():
    """BLAS on one thread: the GP's matrices are tiny, and threads only add overhead (2.5x
    faster on a busy 2-core machine). threadpoolctl comes with scikit-learn."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover
        return contextlib.nullcontext()
    return threadpool_limits(1)


@dataclass(frozen=True)
class SearchConfig:
    """Settings of :class:`AnchorSearch`.

    Attributes:
        space: the search space.
        gain_x: [1/mm] G_x; gain_yz: [1/mm] G_yz; gain_f: [1/mA] G_f (Eq. 2.7).
        force_target: [mA] f_d (the 150 mA threshold).
        critical: [mA] attempts with a larger peak are discarded with ``penalty``.
        depth_target: [m] x_d, depth of a complete insertion past the face.
        penalty: cost of a discarded attempt.
        wall_overshoot: [mA] expected peak over the threshold of a wall contact (level-1
            prior; :meth:`CurrentModel.worst_peak` bounds it).
        length_scale: [m] (y, z) Matern length scales.
        amplitude: prior std of the cost residual (cost units), level 1.
        warm_amplitude: the same for warm-started levels (the prior mean is informed, so
            the residual is smaller and far, unexplored points are not worth a visit).
        noise: std of the cost observations (cost units).
        xi: EI exploration parameter (cost units).
        fit_kernel: fit the kernel hyperparameters by marginal likelihood (skopt default)
            instead of fixing them.
        n_points: skopt acquisition samples per ask (``acquisition="skopt"``).
        acquisition: "grid": maximise EI (with the prior mean) over every untried grid point
            (4961 points, exact); "skopt": ``Optimizer.ask()``, skopt's own EI on the
            residual model (random sampling of ``n_points``; it ignores the prior mean),
            falling back to the grid when it repeats a point. For comparison only.
    """

    space: SearchSpace = field(default_factory=SearchSpace)
    gain_x: float = 1.0
    gain_yz: float = 0.05
    gain_f: float = 0.5
    force_target: float = 150.0
    critical: float = 200.0
    depth_target: float = 0.025
    penalty: float = 60.0
    wall_overshoot: float = 9.0
    length_scale: tuple[float, float] = (0.006, 0.006)
    amplitude: float = 10.0
    warm_amplitude: float = 4.0
    noise: float = 0.5
    xi: float = 0.01
    fit_kernel: bool = False
    n_points: int = 2000
    acquisition: str = "grid"


@dataclass
class Observation:
    """One told attempt: (y, z) [m], peak current [mA], inserted, depth [m] or None, cost J."""

    y: float
    z: float
    current: float
    inserted: bool
    depth: float | None
    cost: float


@dataclass
class SearchResult:
    """Result of :meth:`AnchorSearch.run`: attempts made, success, the (y, z) [m] that
    inserted (None if not), and every attempt."""

    attempts: int
    inserted: bool
    point: tuple[float, float] | None
    history: list[AttemptResult]


def insertion_cost(
    y: float, z: float, current: float, inserted: bool, depth: float | None,
    config: SearchConfig,
) -> float:
    """Eq. 2.7 cost J (to minimise) of one attempt; see the module docstring."""
    if current > config.critical:
        return config.penalty
    if depth is None:
        depth = config.depth_target if inserted else 0.0
    e_x = (config.depth_target - min(depth, config.depth_target)) * 1e3
    e_yz = math.hypot(y, z) * 1e3
    e_f = max(0.0, current - config.force_target)
    return config.gain_x * e_x + config.gain_yz * e_yz + config.gain_f * e_f


class AnchorSearch:
    """GP-EI Bayesian search of one leg's insertion pose (Sec. 2.6).

    ``ask() -> (y, z)`` [m] on the grid; ``tell((y, z), current_mA, inserted, depth_m=None)``
    after each attempt; :meth:`run` loops them against an insertion model.

    The GP models the residual of the cost J (Eq. 2.7) from a prior mean over the grid.
    Level 1: the prior is a wall contact everywhere plus the ``G_yz e_yz`` term, so the search
    starts at the nominal target and spirals out from it. Next levels
    (:meth:`warm_started`): the prior is the previous level's posterior mean (shifted by the
    expected layer offset), so the first ask is the previous success and the learned landscape
    steers the next ones. EI (with this level's best cost as the incumbent) is maximised over
    every untried grid point.

    Args:
        config: SearchConfig.
        seed: random state of the optimizer.
        prior_mean: (2 n_y + 1, 2 n_z + 1) prior cost on the grid (None: the level-1 prior).
        warm: whether the prior is informed (a warm start: ``warm_amplitude``); default:
            whether ``prior_mean`` is given.
    """

    def __init__(self, config: SearchConfig | None = None, seed: int = 0,
                 prior_mean: np.ndarray | None = None, warm: bool | None = None,
                 centre: tuple[float, float] = (0.0, 0.0)) -> None:
        self.config = config or SearchConfig()
        self.seed = int(seed)
        self.centre = (float(centre[0]), float(centre[1]))
        #: how the prior was made (JSON; kept by :meth:`to_dict` for a faithful rebuild)
        self.info: dict = {}
        sp = self.config.space
        shape = (2 * sp.n_y + 1, 2 * sp.n_z + 1)
        self.warm = (prior_mean is not None) if warm is None else bool(warm)
        self.amplitude = self.config.warm_amplitude if self.warm else self.config.amplitude
        if prior_mean is None:
            prior_mean = self.default_prior()
        prior_mean = np.asarray(prior_mean, float)
        if prior_mean.shape != shape or not np.all(np.isfinite(prior_mean)):
            raise ValueError(f"prior_mean must be finite with shape {shape}")
        self.prior_mean = prior_mean
        self.observations: list[Observation] = []
        self._opt = None
        self._told = 0

    def default_prior(self) -> np.ndarray:
        """Level-1 prior cost on the grid: a wall contact (nothing inserted, a stiff peak)
        plus G_yz e_yz, the distance measured from ``centre`` (the nominal target, or where
        the legs already anchored at this level put the level's offset)."""
        cfg, sp = self.config, self.config.space
        wall = insertion_cost(0.0, 0.0, cfg.force_target + cfg.wall_overshoot, False, 0.0, cfg)
        g = sp.grid() * sp.step - np.asarray(self.centre)
        e_yz = np.hypot(g[:, 0], g[:, 1]) * 1e3
        return (wall + cfg.gain_yz * e_yz).reshape(2 * sp.n_y + 1, 2 * sp.n_z + 1)

    def _prior_at(self, idx: np.ndarray) -> np.ndarray:
        sp = self.config.space
        idx = np.asarray(idx, int).reshape(-1, 2)
        return self.prior_mean[idx[:, 0] + sp.n_y, idx[:, 1] + sp.n_z]

    # ------------------------------------------------------------------ optimizer

    def _make_optimizer(self):
        """skopt Optimizer over the integer grid holding the GP (see the module docstring)."""
        from skopt import Optimizer
        from skopt.learning import GaussianProcessRegressor
        from skopt.learning.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel
        from skopt.space import Integer

        cfg, sp = self.config, self.config.space
        ls = [cfg.length_scale[0] / (2 * sp.y_half), cfg.length_scale[1] / (2 * sp.z_half)]
        amp = self.amplitude**2
        if cfg.fit_kernel:
            kernel = (ConstantKernel(amp, (1e-2 * amp, 1e2 * amp))
                      * Matern(ls, length_scale_bounds=[(0.01, 100.0)] * 2, nu=2.5)
                      + WhiteKernel(cfg.noise**2, (1e-6, 1e2 * amp)))
            gp = GaussianProcessRegressor(kernel=kernel, normalize_y=False,
                                          n_restarts_optimizer=0, random_state=self.seed)
        else:
            kernel = (ConstantKernel(amp, "fixed")
                      * Matern(ls, length_scale_bounds="fixed", nu=2.5)
                      + WhiteKernel(cfg.noise**2, "fixed"))
            gp = GaussianProcessRegressor(kernel=kernel, normalize_y=False, optimizer=None,
                                          random_state=self.seed)
        dims = [Integer(-sp.n_y, sp.n_y, name="y"), Integer(-sp.n_z, sp.n_z, name="z")]
        return Optimizer(dims, base_estimator=gp, acq_func="EI", acq_optimizer="sampling",
                         n_initial_points=1, random_state=self.seed,
                         acq_func_kwargs={"xi": cfg.xi},
                         acq_optimizer_kwargs={"n_points": cfg.n_points if cfg.acquisition
                                               == "skopt" else 50})

    def _sync(self):
        """Build the optimizer lazily and tell it the residuals it has not seen yet."""
        if self._opt is None:
            self._opt = self._make_optimizer()
            self._told = 0
        pending = self.observations[self._told:]
        if pending:
            sp = self.config.space
            xs = np.array([sp.to_index(o.y, o.z) for o in pending])
            r = np.array([o.cost for o in pending]) - self._prior_at(xs)
            with warnings.catch_warnings(), _one_thread():
                warnings.simplefilter("ignore")
                self._opt.tell(xs.tolist(), r.tolist())
            self._told = len(self.observations)
        return self._opt

    # ------------------------------------------------------------------ public

    @property
    def attempts(self) -> int:
        """Attempts told so far."""
        return len(self.observations)

    @property
    def found(self) -> tuple[float, float] | None:
        """(y, z) [m] of the successful insertion, or None."""
        for o in self.observations:
            if o.inserted:
                return (o.y, o.z)
        return None

    def tried(self) -> set[tuple[int, int]]:
        """Grid indices already tried."""
        sp = self.config.space
        return {sp.to_index(o.y, o.z) for o in self.observations}

    def posterior(self, idx: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(mean, std) of the modelled cost J at grid indices (G, 2) (default: all)."""
        sp = self.config.space
        idx = sp.grid() if idx is None else np.asarray(idx, int).reshape(-1, 2)
        prior = self._prior_at(idx)
        if not self.observations:
            return prior, np.full(len(idx), self.amplitude)
        opt = self._sync()
        with _one_thread():
            mu, sd = opt.models[-1].predict(opt.space.transform(idx.tolist()), return_std=True)
        return prior + mu, sd

    def expected_improvement(self, idx: np.ndarray | None = None) -> np.ndarray:
        """EI at grid indices (G, 2) (default: all); the incumbent is the best cost so far
        (the prior minimum before the first attempt)."""
        from scipy.stats import norm

        mu, sd = self.posterior(idx)
        if self.observations:
            y_opt = min(o.cost for o in self.observations)
        else:
            y_opt = float(self.prior_mean.min())
        imp = y_opt - mu - self.config.xi
        sd = np.maximum(sd, 1e-9)
        zz = imp / sd
        return imp * norm.cdf(zz) + sd * norm.pdf(zz)

    def ask(self) -> tuple[float, float]:
        """Next (y, z) [m] to try (on the grid, inside the space, never one already tried)."""
        sp = self.config.space
        tried = self.tried()
        grid = sp.grid()
        if len(tried) >= grid.shape[0]:
            raise HoleNotFound("every grid point of the search space has been tried")
        if not self.observations:
            flat = int(np.argmin(self.prior_mean))
            iy, iz = np.unravel_index(flat, self.prior_mean.shape)
            return sp.to_point(int(iy) - sp.n_y, int(iz) - sp.n_z)
        if self.config.acquisition == "skopt":
            opt = self._sync()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                x = opt.ask()
            idx = (int(x[0]), int(x[1]))
            if idx not in tried:
                return sp.to_point(*idx)
        mask = np.array([(int(a), int(b)) not in tried for a, b in grid])
        cand = grid[mask]
        best = cand[int(np.argmax(self.expected_improvement(cand)))]
        return sp.to_point(int(best[0]), int(best[1]))

    def tell(self, point: tuple[float, float], current_mA: float, inserted: bool,
             depth_m: float | None = None) -> float:
        """Record an attempt at ``point`` (y, z) [m]; returns its cost J (Eq. 2.7)."""
        y, z = float(point[0]), float(point[1])
        if not (math.isfinite(y) and math.isfinite(z)) or not self.config.space.contains(y, z):
            raise ValueError(f"point {point} m is outside the search space")
        if not math.isfinite(current_mA):
            raise ValueError(f"current_mA must be finite, got {current_mA!r}")
        if depth_m is not None and not math.isfinite(depth_m):
            raise ValueError(f"depth_m must be finite or None, got {depth_m!r}")
        y, z = self.config.space.to_point(*self.config.space.to_index(y, z))
        cost = insertion_cost(y, z, current_mA, bool(inserted), depth_m, self.config)
        self.observations.append(
            Observation(y, z, float(current_mA), bool(inserted),
                        None if depth_m is None else float(depth_m), cost))
        return cost

    def run(self, insertion_model: InsertionTarget, max_attempts: int = 25) -> SearchResult:
        """ask / attempt / tell until an insertion succeeds or ``max_attempts`` are used."""
        history: list[AttemptResult] = []
        while self.attempts < max_attempts:
            y, z = self.ask()
            res = insertion_model.attempt(y, z)
            history.append(res)
            self.tell((y, z), res.peak_current, res.inserted, res.depth)
            if res.inserted:
                return SearchResult(self.attempts, True, (y, z), history)
        return SearchResult(self.attempts, False, None, history)

    # ------------------------------------------------------------------ warm start / state

    def warm_started(self, shift: tuple[float, float] = (0.0, 0.0),
                     seed: int | None = None) -> AnchorSearch:
        """A search for the next level whose prior mean is this search's posterior mean,
        moved by ``shift`` [m] (the expected layer offset in search coordinates; grid points
        shifted in from outside take the edge value): the thesis's reuse (Sec. 2.6)."""
        sp = self.config.space
        mu, _ = self.posterior()
        mu = mu.reshape(self.prior_mean.shape)
        sy, sz = (int(round(v / sp.step)) for v in shift)
        iy = np.clip(np.arange(mu.shape[0]) - sy, 0, mu.shape[0] - 1)
        iz = np.clip(np.arange(mu.shape[1]) - sz, 0, mu.shape[1] - 1)
        return AnchorSearch(self.config, self.seed + 1 if seed is None else seed,
                            prior_mean=mu[np.ix_(iy, iz)])

    def to_dict(self, include_prior: bool = True) -> dict:
        """JSON-serialisable state (the config is not included: pass it to
        :meth:`from_dict`). ``include_prior=False`` leaves the prior mean out (a warm-started
        search can rebuild it from its parent, as :class:`ClimbSequencer` does)."""
        out = {"seed": self.seed, "warm": self.warm, "centre": list(self.centre),
               "info": dict(self.info),
               "observations": [asdict(o) for o in self.observations]}
        if include_prior:
            out["prior_mean"] = self.prior_mean.tolist()
        return out

    @classmethod
    def from_dict(cls, data: dict, config: SearchConfig | None = None,
                  prior_mean: np.ndarray | None = None) -> AnchorSearch:
        """Rebuild a search from :meth:`to_dict` (the GP is refitted on the next ask);
        ``prior_mean`` overrides (or replaces a missing) stored prior."""
        if prior_mean is None and "prior_mean" in data:
            prior_mean = np.asarray(data["prior_mean"])
        if prior_mean is None and data.get("warm"):
            raise ValueError("a warm-started search needs its prior_mean")
        s = cls(config, seed=int(data["seed"]), prior_mean=prior_mean,
                warm=bool(data.get("warm", prior_mean is not None)),
                centre=tuple(data.get("centre", (0.0, 0.0))))
        s.info = dict(data.get("info", {}))
        s.observations = [Observation(**o) for o in data["observations"]]
        return s


__all__ = ["AnchorSearch", "AttemptResult", "CurrentModel", "HoleNotFound", "InsertionModel",
           "InsertionTarget", "Observation", "SearchConfig", "SearchResult", "SearchSpace",
           "expected_layer_shift", "insertion_cost", "leg_insertion_models", "sample_placement",
           "success_region"]
