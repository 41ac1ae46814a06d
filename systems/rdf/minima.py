"""Per-link closest points of a cloud (the CA task's query, Sec. 3.3.10): the culled,
branch-and-bound ``RobotRdf.link_minima`` and its result, :class:`LinkMinima`.

A mixin of :class:`~.robot.RobotRdf`: the methods use the robot's kinematics, batched fields
and culling volumes (``_body``, ``_X_LM``, ``_pairs``, ``_cull_half``, ``_cull_radius``, ...).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import RdfInputError
from .link import _check_points

CULL_SLACK = 0.005  # [m] extra radius of the culling spheres (covers the fit error)
# branch and bound of link_minima: margin of the ball lower bound over the fit's error [m],
# the band above a link's smallest bound evaluated first [m], and the number of candidate
# pairs below which every candidate is evaluated
PRUNE_SLACK = 0.03
BNB_BAND = 0.02
BNB_MIN_PAIRS = 256


@dataclass
class LinkMinima:
    """Per-link closest point of a cloud (for the collision-avoidance task, Sec. 3.3.10).

    Attributes:
        distance: (L,) [m] minimum signed distance of each link to its (unmasked) points;
            inf where no point is within the cutoff.
        index: (L,) int index into p_W of that point, -1 if none.
        gradient_p: (L, 3) world-frame gradient d f_l / d p at that point (the outward
            normal, |g| ~ 1); zeros if none.
        p_robot_W: (L, 3) [m] that point projected onto the link's zero level set
            (Eq. 3.69); NaN if none.
        jacobian_q: (L, nq) d distance / d q at the fixed point [m/rad]; zeros if none.
        link_names: the L links.
    """

    distance: np.ndarray
    index: np.ndarray
    gradient_p: np.ndarray
    p_robot_W: np.ndarray
    jacobian_q: np.ndarray
    link_names: list[str]
    p_obstacle_W: np.ndarray | None = None  # (L, 3) [m] the closest cloud points (NaN: none)

    @property
    def found(self) -> np.ndarray:
        """(L,) bool: links with a point within the cutoff."""
        return self.index >= 0



class LinkMinimaMixin:
    """``link_minima`` and its culling / branch-and-bound helpers (see the module)."""

    def _frames(self, q1: np.ndarray) -> dict:
        """Per-configuration data of the culled queries for q1 (1, nq), cached with the FK.

        Keys: ``rot`` (L, 3, 3) / ``org`` (L, 3) X_WM of every link mesh; ``At`` (3L, 3),
        ``bt`` (3, L, 1): the normalised mesh-frame coordinates (Eq. 3.35, 3.73)
        x_l = (R_l^T (p - t_l) - c_l) / s_l of points p (M, 3) for all links are
        (At @ p.T).reshape(3, L, M) - bt, one product; ``mid``/``half`` (3,) [m] a world
        box containing every link's culling box before growing; ``A1``, ``C`` (nq, 3) the
        joint terms of the q Jacobian (see :meth:`link_minima`).
        """
        X, axis_w, origin_w = self._forward_one(q1)
        cached = self._fk_cache
        if cached[2] is not None:
            return cached[2]
        x_wm = X[0, self._body] @ self._X_LM  # (L, 4, 4)
        rot, org = x_wm[:, :3, :3], x_wm[:, :3, 3]
        ev = self._pairs
        c = ev.centers.T  # (L, 3) [m] normalisation centres, mesh frame
        c_w = (rot @ c[..., None])[..., 0] + org
        h_w = (np.abs(rot) @ self._cull_half[..., None])[..., 0]
        lo, hi = (c_w - h_w).min(axis=0), (c_w + h_w).max(axis=0)
        s = ev.scales
        rs = rot / s[:, None, None]
        a = axis_w[0, self._q_body]  # (nq, 3) joint axes, world
        o = origin_w[0, self._q_body]  # points on them
        pri = self._q_prismatic[:, None]
        fr = {"rot": rot, "org": org,
              "At": np.ascontiguousarray(rs.transpose(2, 0, 1).reshape(-1, 3)),
              "bt": ((np.einsum("lji,lj->il", rot, org) + c.T) / s)[..., None],
              "mid": 0.5 * (lo + hi), "half": 0.5 * (hi - lo),
              "A1": np.where(pri, 0.0, a),
              "C": np.where(pri, -a, a[:, [1, 2, 0]] * o[:, [2, 0, 1]]
                            - a[:, [2, 0, 1]] * o[:, [1, 2, 0]])}  # a x o
        fr["at3"] = fr["At"].reshape(3, len(rot), 3)  # the kernel's layouts (views)
        fr["bt2"] = fr["bt"][..., 0]
        self._fk_cache = (cached[0], cached[1], fr)
        return fr

    def _cull(self, fr: dict, p: np.ndarray, grow: float, mask: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Candidate (link, point) pairs: points within ``grow`` [m] of a link's culling ball
        and box (about its normalisation centre, both containing the mesh).

        One pass over all P points against the robot-wide box, then the survivors (M) in
        every link's normalised mesh frame at once. Returns ``sel`` (M,) the surviving point
        indices, ``y`` (3, L * M) those points' normalised coordinates x (Eq. 3.35) in every
        link (column l * M + m: point sel[m] for link l), ``r2`` (L * M,) their |x|^2, and
        ``pair`` (K,) the candidate columns (link-major, points ascending within a link).
        """
        # column-wise tests: numpy reductions over a length-3 axis are slow
        mid, half = fr["mid"], fr["half"] + grow
        inb = np.abs(p[:, 0] - mid[0]) <= half[0]
        inb &= np.abs(p[:, 1] - mid[1]) <= half[1]
        inb &= np.abs(p[:, 2] - mid[2]) <= half[2]
        sel = np.flatnonzero(inb)
        M, L = len(sel), len(self._body)
        y = (fr["At"] @ p[sel].T).reshape(3, L, M)
        y -= fr["bt"]
        s = self._pairs.scales
        bh = ((self._cull_half + grow) / s[:, None]).T[..., None]  # (3, L, 1)
        cand = np.abs(y[0]) <= bh[0]
        cand &= np.abs(y[1]) <= bh[1]
        cand &= np.abs(y[2]) <= bh[2]
        r2 = y[0] * y[0]
        r2 += y[1] * y[1]
        r2 += y[2] * y[2]
        reach = (self._cull_radius + grow) / s
        cand &= r2 <= (reach * reach)[:, None]
        if mask is not None:
            cand &= mask[:, sel]
        return sel, y.reshape(3, L * M), r2.ravel(), np.flatnonzero(cand)

    def _minimum_candidates(self, pair: np.ndarray, M: int, y: np.ndarray, r2: np.ndarray,
                            cut: float) -> tuple[np.ndarray, np.ndarray]:
        """Values at the candidate pairs that can hold their link's minimum (branch and
        bound): a point at distance r from a link's ball centre is at least r - R_l -
        PRUNE_SLACK from the fitted surface (R_l the ball radius; the slack covers the fit's
        error). Each link's pairs whose bound is within BNB_BAND of its smallest bound are
        evaluated first; of the others only those whose bound is below their link's best
        value so far can still win. Returns the evaluated pairs and their values [m]."""
        ev = self._pairs
        lk = pair // M  # link-major: pairs are sorted by link
        if len(pair) <= BNB_MIN_PAIRS:
            return pair, ev.values_x(lk, y[:, pair], r2[pair])
        L = len(self.link_names)
        bound = np.sqrt(r2[pair]) * ev.scales[lk] - self._cull_radius[lk] - PRUNE_SLACK
        starts = np.flatnonzero(np.r_[True, lk[1:] != lk[:-1]])
        low = np.full(L, np.inf)
        low[lk[starts]] = np.minimum.reduceat(bound, starts)
        first = bound <= low[lk] + BNB_BAND
        i1 = np.flatnonzero(first)
        d1 = ev.values_x(lk[i1], y[:, pair[i1]], r2[pair[i1]])
        best = np.full(L, cut)
        np.minimum.at(best, lk[i1], d1)
        i2 = np.flatnonzero(~first & (bound <= best[lk]))
        if len(i2) == 0:
            return pair[i1], d1
        d2 = ev.values_x(lk[i2], y[:, pair[i2]], r2[pair[i2]])
        return np.concatenate([pair[i1], pair[i2]]), np.concatenate([d1, d2])

    def _kernel_data(self) -> object | None:
        """The :class:`~._kernels.KernelData` of the compiled link_minima path, or None where
        it does not apply (CP fields, ellipsoidal extension, numba not importable)."""
        if self._kernel is None:
            self._kernel = False
            if self.projection == "sphere" and not self._pairs.cp:
                from . import _kernels

                if _kernels.AVAILABLE:
                    self._kernel = _kernels.prepare(self._batch.weights, self._pairs.orders)
        return self._kernel or None

    def _minima_compiled(self, kd: object, fr: dict, p: np.ndarray, cut: float,
                         mask: np.ndarray | None
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per-link winners of the compiled path (:func:`~._kernels.link_minima_kernel`):
        distance (L,) [m], point index (L,) (-1: none), normalised coordinates x (L, 3)
        (Eq. 3.35) and mesh-frame gradient (L, 3) there."""
        from ._kernels import link_minima_kernel

        grow = cut + CULL_SLACK
        s = self._pairs.scales
        reach = (self._cull_radius + grow) / s
        d, idx, x, g, self._kernel_evals = link_minima_kernel(
            kd, np.ascontiguousarray(p), fr["mid"], fr["half"] + grow, fr["at3"], fr["bt2"],
            (self._cull_half + grow) / s[:, None], reach * reach, s, self._cull_radius, mask,
            cut, PRUNE_SLACK, self.tau, self.bound_tables)
        return d, idx, x, g

    def link_minima(self, q: np.ndarray, p_W: np.ndarray, cutoff: float,
                    point_mask: np.ndarray | None = None, project_steps: int = 1,
                    conservative: bool = False) -> LinkMinima:
        """Per link, the closest point of a cloud within ``cutoff`` (culled; for the CA task).

        Culling (Sec. 3.3.10): each link's bounding ball and mesh-frame bounding box of
        its repaired mesh, both about its normalisation centre, are placed by FK; one
        vectorised pass drops the points outside a world box around all of them grown by
        g = cutoff + CULL_SLACK, and of the rest only the (link, point) pairs inside both
        the ball and the box grown by g are evaluated (a point within ``cutoff`` of the
        link's surface lies in both, so the result is that of :meth:`query` for all of
        them). The surviving pairs are evaluated in one flat batch for their values only
        (:meth:`~.fast.PairEvaluator.values_x`, Eq. 3.71-3.73); per link the point of
        smallest signed distance with f <= cutoff is kept (ties: the lowest point index),
        and the gradient, projection and q Jacobian are computed only at those (<= L)
        points. For dense fields with the spherical extension and numba importable, the
        culling, the values, a best-first branch and bound per link and the winners'
        gradients and outputs run as one compiled pass (:mod:`._kernels`); the result is the
        same (to rounding). Its bound is rigorous (BOUND_TABLES): the Bernstein convex hull
        over subdivided cells of the fit (Eq. 3.30-3.32) inside the unit ball and along the
        ray of the extension (Eq. 3.37-3.40) outside, from tables built on first use
        (:func:`~._kernels.bound_tables`), so only a few pairs per link are evaluated.

        Args:
            q: one configuration (nq,) [rad, m].
            p_W: (P, 3) [m] cloud in the robot's world frame; P = 0 gives "no point".
            cutoff: [m] > 0; points farther from a link are ignored (inf allowed: no cull).
            point_mask: (L, P) bool, False: point i is ignored for link l (self-filtering:
                a link's cloud excludes its own and adjacent links' points).
            project_steps: steps of Eq. (3.69), p <- p - alpha grad f / |grad f| with the
                Newton length alpha = f / |grad f| (capped at 2 |f|), that move the closest
                point onto the link's zero level set for ``p_robot_W`` (1 step: exact for
                a true SDF; for the fit the residual is second order outside the link).
            conservative: distances f_l - delta_l (:attr:`margins`), the cutoff applied to
                them; the winners, gradients, ``p_robot_W`` (on the fitted surface f_l = 0)
                and ``jacobian_q`` are those of the plain field.
        Returns:
            :class:`LinkMinima`: distance (L,), index (L,), gradient_p (L, 3), p_robot_W
            (L, 3), jacobian_q (L, nq) = d distance / d q at the fixed point
            (-grad_p f . v_k, v_k the link's point velocity per unit q_k), p_obstacle_W.
        """
        q2, _ = self._check_q(q)
        if q2.shape[0] != 1:
            raise RdfInputError(f"link_minima takes one configuration q ({self.nq},), got "
                                f"{np.shape(q)}")
        try:
            cut = float(cutoff)
        except (TypeError, ValueError):
            raise RdfInputError(f"cutoff must be a number [m], got {cutoff!r}") from None
        if not cut > 0:
            raise RdfInputError(f"cutoff must be > 0 [m], got {cutoff!r}")
        if conservative:
            return self._conservative_minima(q, p_W, cut, point_mask, project_steps)
        p = np.asarray(p_W, dtype=float)
        if not (p.ndim == 2 and p.shape == (0, 3)):
            p = _check_points(p, "p_W")
        L, P, nq = len(self.link_names), len(p), self.nq
        if point_mask is not None:
            m = np.asarray(point_mask)
            if m.shape != (L, P) or m.dtype != bool:
                raise RdfInputError(f"point_mask must be a bool array of shape (L, P) = "
                                    f"({L}, {P}), got {m.dtype} {m.shape}")
        out = LinkMinima(np.full(L, np.inf), np.full(L, -1), np.zeros((L, 3)),
                         np.full((L, 3), np.nan), np.zeros((L, nq)), list(self.link_names),
                         np.full((L, 3), np.nan))
        if P == 0:
            return out
        fr = self._frames(q2)
        mk = m if point_mask is not None else None
        kd = self._kernel_data()
        ev = self._pairs
        if kd is not None:  # culling, values and per-link minima in one compiled pass
            dk, idx, xk, gk = self._minima_compiled(kd, fr, p, cut, mk)
            steps = max(int(project_steps), 0)
            if steps <= 1:  # and the winners' outputs (the numpy code below, fused)
                from ._kernels import finish

                finish(idx, dk, xk, gk, ev.scales, ev.centers, fr["rot"], fr["org"], p,
                       fr["C"], fr["A1"], self._moves, steps, out)
                return out
            lw = np.flatnonzero(idx >= 0)
            if len(lw) == 0:
                return out
            # with the value and gradient at the winners (Eq. 3.71-3.73)
            pw, yw, dw, gg = idx[lw], xk[lw].T, dk[lw], gk[lw]
        else:
            sel, y, r2, pair = self._cull(fr, p, cut + CULL_SLACK, mk)
            if len(pair) == 0:
                return out
            M = len(sel)
            # values of the candidate pairs that can hold a link's minimum (no gradients),
            # then per link the smallest
            pair, d = self._minimum_candidates(pair, M, y, r2, cut)
            dm = np.full(L * M, np.inf)
            dm[pair] = np.where(d <= cut, d, np.inf)
            dm = dm.reshape(L, M)
            am = dm.argmin(axis=1)  # the first (lowest point index) of equal minima
            lw = np.flatnonzero(dm[np.arange(L), am] < np.inf)
            if len(lw) == 0:
                return out
            pw, yw = sel[am[lw]], y[:, lw * M + am[lw]]
            # value and gradient only at the winners (Eq. 3.71-3.73)
            dw, gg = ev.evaluate_x(lw, yw)
            gg = gg.T  # (W, 3) mesh frame
        self._winner_outputs(out, fr, p, lw, pw, yw, dw, gg, project_steps)
        return out

    def _winner_outputs(self, out: LinkMinima, fr: dict, p: np.ndarray, lw: np.ndarray,
                        pw: np.ndarray, yw: np.ndarray, dw: np.ndarray, gg: np.ndarray,
                        project_steps: int) -> None:
        """Fill ``out`` at the winners lw (W,) of the numpy path: points pw (W,), normalised
        coordinates yw (3, W), values dw (W,) and mesh-frame gradients gg (W, 3): the world
        gradient, the Eq. 3.69 projection onto the zero level set, the q Jacobian."""
        ev = self._pairs
        s_w = ev.scales[lw]
        x = yw.T * s_w[:, None] + ev.centers[:, lw].T  # (W, 3) [m], M
        rot, org = fr["rot"][lw], fr["org"][lw]
        g_w = (rot @ gg[..., None])[..., 0]
        # Eq. (3.69) in the mesh frame, then back to W
        dd = dw
        for st in range(max(int(project_steps), 0)):
            if st > 0:
                dd, gg = ev.evaluate(lw, x)
            gn = np.sqrt(np.maximum(np.einsum("ki,ki->k", gg, gg), 1e-24))
            # Newton length alpha = f / |grad f|, at most 2 |f| (deep inside a link the fit's
            # gradient can be small)
            x = x - (dd / (gn * np.maximum(gn, 0.5)))[:, None] * gg
        p_rob = (rot @ x[..., None])[..., 0] + org
        # d f / d q_k = -grad f . v_k(p): v_k = a_k x (p - o_k) (revolute) or a_k
        # (prismatic), i.e. -a_k . (p x grad f) + grad f . (a_k x o_k) resp. -grad f . a_k:
        # jac = -(p x g) A1^T + g C^T with the per-q A1, C of _frames
        pp = p[pw]
        pxg = pp[:, [1, 2, 0]] * g_w[:, [2, 0, 1]] - pp[:, [2, 0, 1]] * g_w[:, [1, 2, 0]]
        jac = (g_w @ fr["C"].T - pxg @ fr["A1"].T) * self._moves[lw]
        out.distance[lw], out.index[lw], out.gradient_p[lw] = dw, pw, g_w
        out.p_robot_W[lw], out.jacobian_q[lw], out.p_obstacle_W[lw] = p_rob, jac, pp

    def _conservative_minima(self, q: np.ndarray, p_W: np.ndarray, cut: float,
                             point_mask: np.ndarray | None, project_steps: int) -> LinkMinima:
        """link_minima of f_l - delta_l: the plain minima within cut + max delta (a per-link
        constant, or the increasing far-field shift of :meth:`_conservative`, does not move
        a link's argmin), shifted (gradient and Jacobian times the shift's slope), and
        dropped where the shifted minimum exceeds the cutoff."""
        delta = self._margin_vector()
        m = self.link_minima(q, p_W, cut + float(delta.max()), point_mask, project_steps,
                             conservative=False)
        if self._far_margins is None:
            m.distance = m.distance - delta
        else:
            fin = np.isfinite(m.distance)
            dc, slope = self._conservative(np.where(fin, m.distance, 0.0)[:, None])
            m.distance = np.where(fin, dc[:, 0], m.distance)
            k = np.where(fin, slope[:, 0], 1.0)
            m.gradient_p, m.jacobian_q = m.gradient_p * k[:, None], m.jacobian_q * k[:, None]
        drop = m.found & (m.distance > cut)
        if drop.any():
            m.distance[drop], m.index[drop] = np.inf, -1
            m.gradient_p[drop], m.jacobian_q[drop] = 0.0, 0.0
            m.p_robot_W[drop] = np.nan
            if m.p_obstacle_W is not None:
                m.p_obstacle_W[drop] = np.nan
        return m

