"""The robot distance field f_R(p, q) = min_k f_k(T_k(q)^-1 p) (thesis Eq. 3.29, 3.70-3.73).

:class:`RobotRdf` holds one link SDF per link with visual geometry and the robot's kinematic
tree, extracted once from a Drake ``MultibodyPlant`` (``models.add_model``); queries then run
batched numpy forward kinematics (checked against Drake in the tests) and evaluate all links,
configurations and points in one padded batch.

Frames and units: points ``p_W`` [m] are in the robot's world frame W of its own plant, in
which its base is welded at the identity (for a robot placed elsewhere, transform the points
by X_BW first, as :class:`~.system.RdfQuerySystem` does). ``q`` [rad, m] holds the registry's
controlled joints (``robot_info(name).joint_names``); the other joints (the Panda's fingers)
stay at their default positions. Distances are in metres, gradients dimensionless (w.r.t.
p) or [m/rad], [m/m] (w.r.t. q).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from .cp import CPField, fit_link_cp, select_rank
from .errors import MissingWeightsError, RdfInputError, WeightsMismatchError
from .farfield import (
    FAR_CALIBRATION_POINTS,
    FAR_CALIBRATION_SEED,
    FarField,
    FarFieldMixin,
    FarFieldPairs,
    conservative_shift,
)
from .fast import PairEvaluator
from .kinematics import PRISMATIC, KinematicTree, kinematic_tree_from_plant
from .link import DEFAULT_TAU, LinkSdf, SdfBatch, _check_points
from .margins import CALIBRATION_POINTS, CALIBRATION_SEED, calibrate_weights, stored_margins
from .meshes import geometry_hash
from .minima import (  # noqa: F401 (constants and LinkMinima re-exported)
    BNB_BAND,
    BNB_MIN_PAIRS,
    CULL_SLACK,
    PRUNE_SLACK,
    LinkMinima,
    LinkMinimaMixin,
)
from .storage import RobotWeights, load_weights
from .urdf import link_visuals
from .weights import find_weights, train_robot

__all__ = ["LinkMinima", "RdfQueryResult", "RobotRdf", "kinematic_tree_from_plant"]

# default of RobotRdf.bound_tables: the compiled path bounds the pairs by the rigorous
# Bernstein tables of :func:`._kernels.bound_tables` (False: by the ball bound less
# PRUNE_SLACK, as the numpy path)
BOUND_TABLES = True


@dataclass
class RdfQueryResult:
    """Batched RDF query result for C configurations, L links and P points.

    Attributes:
        distance: (C, L, P) [m] signed distance of each point to each link.
        gradient_p: (C, L, P, 3) gradient w.r.t. the point, world frame (outward normal).
        gradient_q: (C, L, P, nq) gradient w.r.t. q, or None if not asked for.
        points: (P, 3) [m] the query points (world frame).
        link_names: the L links.
    """

    distance: np.ndarray
    gradient_p: np.ndarray
    gradient_q: np.ndarray | None
    points: np.ndarray
    link_names: list[str]

    @property
    def min_distance(self) -> np.ndarray:
        """(C, P) [m] f_R: the minimum over links (Eq. 3.29)."""
        return self.distance.min(axis=1)

    @property
    def min_link(self) -> np.ndarray:
        """(C, P) index of the closest link."""
        return self.distance.argmin(axis=1)

    @property
    def min_gradient_p(self) -> np.ndarray:
        """(C, P, 3) gradient of f_R w.r.t. the point (that of the closest link)."""
        idx = self.min_link[:, None, :, None]
        return np.take_along_axis(self.gradient_p, idx, axis=1)[:, 0]

    @property
    def min_gradient_q(self) -> np.ndarray | None:
        """(C, P, nq) gradient of f_R w.r.t. q (that of the closest link)."""
        if self.gradient_q is None:
            return None
        idx = self.min_link[:, None, :, None]
        return np.take_along_axis(self.gradient_q, idx, axis=1)[:, 0]

    def closest_pairs(self) -> dict[str, np.ndarray]:
        """Per configuration and link, the closest obstacle point and its robot-side partner.

        Returns a dict of arrays: ``distance`` (C, L), ``point_index`` (C, L),
        ``p_obstacle`` (C, L, 3), ``p_robot`` (C, L, 3) (p_obstacle moved by -d along the
        normalised gradient: the corresponding point on the link's zero level set),
        ``gradient_p`` (C, L, 3) and, if computed, ``gradient_q`` (C, L, nq).
        """
        idx = self.distance.argmin(axis=2)  # (C, L)
        d = np.take_along_axis(self.distance, idx[..., None], axis=2)[..., 0]
        g = np.take_along_axis(self.gradient_p, idx[..., None, None], axis=2)[:, :, 0]
        p_obs = self.points[idx]
        n = g / np.maximum(np.linalg.norm(g, axis=-1, keepdims=True), 1e-12)
        out = {"distance": d, "point_index": idx, "p_obstacle": p_obs,
               "p_robot": p_obs - d[..., None] * n, "gradient_p": g}
        if self.gradient_q is not None:
            out["gradient_q"] = np.take_along_axis(
                self.gradient_q, idx[..., None, None], axis=2)[:, :, 0]
        return out


class RobotRdf(LinkMinimaMixin, FarFieldMixin):
    """Robot distance function of one registry robot (see the module docstring).

    Build with :meth:`load`. ``link_names``, ``nq`` and ``joint_names`` describe what
    :meth:`query` expects and returns.
    """

    def __init__(self, robot_name: str, weights: RobotWeights, tree: KinematicTree,
                 joint_names: Sequence[str], projection: str = "sphere",
                 tau: float = DEFAULT_TAU, fields: Mapping[int, CPField] | None = None,
                 source: Path | None = None, margins: np.ndarray | None = None,
                 far_fields: Mapping[int, FarField] | None = None) -> None:
        self.robot_name = robot_name
        self.weights = weights
        self.tree = tree
        self.joint_names = list(joint_names)
        self.projection = projection
        self.tau = tau
        self.source = source
        self.cp_fields = dict(fields or {})
        self.link_names = [n for n in weights.links if n in tree.index]
        lost = [n for n in weights.links if n not in tree.index]
        if lost:
            raise WeightsMismatchError(f"weights name links {lost} that {robot_name!r} lacks")
        self._sdfs: dict[int, LinkSdf] = {}
        for i, m in enumerate(weights.meshes):
            self._sdfs[i] = LinkSdf(m.model, projection, tau, self.cp_fields.get(i))
        self._batch = SdfBatch([self._sdfs[weights.links[n][0]] for n in self.link_names])
        self._body = np.array([tree.index[n] for n in self.link_names])
        self._X_LM = np.stack([weights.links[n][1] for n in self.link_names])
        self._pairs = PairEvaluator(self._batch)
        # the compiled link_minima kernel (:mod:`._kernels`): dense fields with the spherical
        # extension, where numba is importable; built on first use (False: numpy path)
        self._kernel: object | None = None
        self._kernel_evals = 0  # pairs the last compiled link_minima evaluated
        # how the compiled link_minima prunes pairs: the rigorous table bound (True) or the
        # ball bound less PRUNE_SLACK (False); the minima are the same either way
        self.bound_tables = BOUND_TABLES
        # FK of the last configuration and what the culled queries derive from it
        self._fk_cache: tuple[bytes, tuple, dict | None] | None = None
        # culling volumes (Sec. 3.3.10) of each repaired mesh: its minimal ball in the link
        # frame (public), and, for the culled queries, the ball and the axis-aligned box
        # about the normalisation centre c (the box centre) in the mesh frame: radius
        # max |v - c|, half extents max |v - c| per axis [m]
        cen, rad, c_rad, c_half = [], [], [], []
        for li, n in enumerate(self.link_names):
            i, x_lm = weights.links[n]
            v = np.asarray(weights.meshes[i].mesh.vertices, float)
            c_m, r = trimesh.nsphere.minimum_nsphere(v)
            cen.append(x_lm[:3, :3] @ c_m + x_lm[:3, 3])
            rad.append(float(r) * (1.0 + 1e-9) + 1e-9)
            rel = np.abs(v - self._pairs.centers[:, li])
            c_rad.append(float(np.sqrt((rel * rel).sum(axis=1).max())) * (1.0 + 1e-9) + 1e-9)
            c_half.append(rel.max(axis=0) * (1.0 + 1e-9) + 1e-9)
        self.sphere_center_L = np.array(cen)  # (L, 3) [m]
        self.sphere_radius = np.array(rad)  # (L,) [m]
        self._cull_radius = np.array(c_rad)  # (L,) [m]
        self._cull_half = np.array(c_half)  # (L, 3) [m]
        # joint data of the q Jacobian: the body whose joint each q_k drives
        qb = np.full(tree.nq, -1)
        for b, k in enumerate(tree.q_index):
            if k >= 0:
                qb[k] = b
        self._q_body = qb
        self._q_prismatic = tree.joint_type[qb] == PRISMATIC
        self._moves = tree.moves[self._body]  # (L, nq)
        # one-sided safety margins (L,) [m] of the conservative queries (:mod:`.margins`):
        # given, else those stored with the weights for this evaluator (None: none)
        self._margins = (np.asarray(margins, float).copy() if margins is not None
                         else stored_margins(weights, self.link_names, projection, tau)
                         if not (self.cp_fields or far_fields) else None)
        # exact far fields away from the surface (:mod:`.farfield`), {mesh index: table}:
        # every pair evaluation blends into them; the compiled link_minima kernel (whose
        # bound tables follow the plain extension) is then not used
        self.far_fields = dict(far_fields or {})
        # one-sided far-field margins (L,) [m] (:func:`~.farfield.conservative_shift`; set
        # by calibrate_margins; None: the conservative queries subtract the near ones)
        self._far_margins: np.ndarray | None = None
        if self.far_fields:
            self._pairs = FarFieldPairs(self._batch, [self.far_fields.get(
                weights.links[n][0]) for n in self.link_names])
            self._kernel = False

    # ------------------------------------------------------------------ construction
    @classmethod
    def load(
        cls,
        robot_name: str,
        order: int | Mapping[str, int] = 8,
        *,
        weights_dir: str | Path | None = None,
        train: bool = True,
        projection: str = "sphere",
        tau: float = DEFAULT_TAU,
        check_source: bool = True,
        progress: bool = True,
        far_field: bool = False,
        **train_kwargs,
    ) -> RobotRdf:
        """Load the weights of ``robot_name`` at ``order`` (training them on first use).

        Args:
            robot_name: registry model name (e.g. "panda").
            order: N per link (int or {link: N}).
            weights_dir: look (and train into) only this folder; default models/rdf/ then
                the URA cache.
            train: train if no weights exist (else MissingWeightsError).
            projection: "sphere" (default, Eq. 3.37-3.40) or "ellipsoid" (Eq. 3.41-3.51)
                domain extension.
            tau: blending length of the C^1 extension (normalised units; 0: thesis form).
            check_source: verify that the URDF's visual meshes still hash to what the
                weights were trained on (WeightsMismatchError otherwise).
            progress: tqdm bar while training.
            far_field: blend into the exact far field (:meth:`with_far_field`, cached).
            train_kwargs: passed to :func:`~.weights.train_robot` (config, ...).
        """
        from ura import models

        info = models.robot_info(robot_name)
        dirs = None if weights_dir is None else [Path(weights_dir)]
        stem = find_weights(robot_name, order, dirs)
        if stem is None:
            if not train:
                raise MissingWeightsError(
                    f"no RDF weights for {robot_name!r} at order {order} in "
                    f"{dirs or 'models/rdf/ or the cache'}; run `ura rdf train --robot "
                    f"{robot_name}` or load with train=True")
            stem = train_robot(robot_name, order, out_dir=weights_dir, progress=progress,
                               **train_kwargs)
        weights = load_weights(stem)
        if weights.robot != robot_name:
            raise WeightsMismatchError(f"{stem}: weights are for {weights.robot!r}, "
                                       f"not {robot_name!r}")
        for name, (i, _) in weights.links.items():
            want = order if isinstance(order, int) else order.get(name)
            got = weights.meshes[i].model.order
            if want is not None and got != want:
                raise WeightsMismatchError(f"{stem}: link {name!r} has order {got}, asked for "
                                           f"{want}")
        if check_source:
            _check_sources(weights, models.get_model(robot_name).path(), stem)
        from pydrake.multibody.plant import MultibodyPlant

        plant = MultibodyPlant(0.0)
        instances = models.add_model(plant, robot_name)
        plant.Finalize()
        (instance,) = instances.values()
        tree = kinematic_tree_from_plant(plant, instance, info.joint_names)
        rdf = cls(robot_name, weights, tree, info.joint_names, projection, tau, source=stem)
        return rdf.with_far_field() if far_field else rdf

    def compress(self, max_error: float = 1e-3, max_rank: int | None = None,
                 rank: int | None = None, samples: int = 3000, seed: int = 0) -> RobotRdf:
        """A copy whose link fields are CP models (Sec. 3.3.11).

        Default: per link the smallest rank with |f - f_CP| <= ``max_error`` [m] guaranteed
        everywhere (see :mod:`.cp`). With ``rank``: every link at that rank, fitted for the
        field where it is queried (:func:`~.cp.fit_link_cp`: field-metric ALS refitted on
        ``samples`` surface points per noise scale of the training distribution); far
        smaller field errors for the rank than Eq. (3.82)'s weight fit, without the
        guarantee (``ura bench rdf`` measures them)."""
        fields = {}
        for i, m in enumerate(self.weights.meshes):
            if rank is not None:
                norm = m.model.normalisation
                surf = np.asarray(m.mesh.sample(int(samples), seed=seed + i), float)
                fields[i] = fit_link_cp(m.model.weights, surf, norm.center, norm.scale,
                                        int(rank), seed=seed + i)
                continue
            cp, _ = select_rank(m.model.weights, max_error / m.model.normalisation.scale,
                                max_rank)
            fields[i] = cp
        # |f_CP - f| <= max_error everywhere (select_rank's guarantee) keeps the margin + that
        # one-sided; the rank fits have no such bound (calibrate_margins() on the copy)
        margins = (self._margins + max_error
                   if rank is None and self._margins is not None else None)
        return RobotRdf(self.robot_name, self.weights, self.tree, self.joint_names,
                        self.projection, self.tau, fields, self.source, margins,
                        self.far_fields or None)

    # ------------------------------------------------------------------ properties
    @property
    def nq(self) -> int:
        """Number of joint positions :meth:`query` expects."""
        return self.tree.nq

    @property
    def cp_ranks(self) -> dict[str, int]:
        """{link: CP rank} if compressed, else {}."""
        if not self.cp_fields:
            return {}
        return {n: self.cp_fields[self.weights.links[n][0]].rank for n in self.link_names}

    def _link(self, name: str) -> tuple[int, np.ndarray]:
        if name not in self.weights.links:
            raise RdfInputError(f"unknown link {name!r}; links: {self.link_names}")
        return self.weights.links[name]

    def link_mesh(self, name: str) -> trimesh.Trimesh:
        """The repaired mesh link ``name``'s SDF was trained on, in the link frame [m]."""
        i, x_lm = self._link(name)
        mesh = self.weights.meshes[i].mesh.copy()
        mesh.apply_transform(x_lm)
        return mesh

    def link_sdf(self, name: str, p_L: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance (P,) [m] and gradient (P, 3) of link ``name`` at p_L (P, 3) [m],
        link frame."""
        i, x_lm = self._link(name)
        p = _check_points(p_L, "p_L")
        r, t = x_lm[:3, :3], x_lm[:3, 3]
        d, g = self._mesh_field(i, (p - t) @ r)  # p_M = R^T (p_L - t)
        return d, g @ r.T

    @property
    def margins(self) -> dict[str, float] | None:
        """{link: delta_l [m]}: the one-sided safety margins that the conservative queries
        subtract (:mod:`.margins`: f - delta_l <= f_exact on >= 99.9 % of near-surface
        points with 99 % confidence), or None where none is calibrated for this evaluator."""
        if self._margins is None:
            return None
        return {n: float(m) for n, m in zip(self.link_names, self._margins, strict=True)}

    def _margin_vector(self) -> np.ndarray:
        if self._margins is None:
            raise RdfInputError(
                f"no safety margins calibrated for {self.robot_name!r} with the "
                f"{self.projection!r} extension, tau = {self.tau}"
                f"{' and CP fields' if self.cp_fields else ''}: call calibrate_margins() "
                "first (or load the stored weights with the default evaluator)")
        return self._margins

    def calibrate_margins(self, n: int = CALIBRATION_POINTS, seed: int = CALIBRATION_SEED,
                          far_n: int = FAR_CALIBRATION_POINTS,
                          far_seed: int = FAR_CALIBRATION_SEED) -> dict[str, dict]:
        """Calibrate the safety margins of this evaluator (projection, tau, CP fields) on n
        near-surface points per mesh (:func:`~.margins.calibrate_weights`, ~5 s per 1e5
        points and mesh) and use them from now on (in memory; the stored ones are written
        by :func:`~.weights.train_robot`). With a far field, also the one-sided far margins
        on far_n points 3-40 cm from each mesh with a table (:mod:`.farfield`; record key
        ``far_field_margin``). Returns {link: margin record}."""
        recs = (self._calibrate_far(n, seed) if self.far_fields else
                calibrate_weights(self.weights, self.projection, self.tau, n, seed,
                                  self.cp_fields))
        per = {name: recs[self.weights.links[name][0]] for name in self.link_names}
        self._margins = np.array([per[n]["margin_m"] for n in self.link_names])
        if self.far_fields:
            far = self._calibrate_beyond(far_n, far_seed)
            fm = []
            for name, m in zip(self.link_names, self._margins, strict=True):
                rec = far[self.weights.links[name][0]]
                per[name] = dict(per[name], far_field_margin=rec)
                fm.append(m if rec is None else rec["margin_m"])
            self._far_margins = np.array(fm)
        return per

    @property
    def far_margins(self) -> dict[str, float] | None:
        """{link: delta_far [m]}: the one-sided far-field margins of the conservative
        queries beyond 3 cm (:func:`~.farfield.conservative_shift`; a link whose mesh has
        no table: its near margin, a constant shift), or None where none are calibrated (no
        far field, or calibrate_margins not called)."""
        if self._far_margins is None:
            return None
        return {n: float(m) for n, m in zip(self.link_names, self._far_margins, strict=True)}

    def _conservative(self, d: np.ndarray) -> tuple[np.ndarray, np.ndarray | float]:
        """The conservative distances of d (..., L, P) [m] (link axis -2) and the slope
        d f_c / d f (same shape, or 1.0): f - delta_l, or with calibrated far margins the
        distance-dependent shift of :func:`~.farfield.conservative_shift`."""
        delta = self._margin_vector()
        if self._far_margins is None:
            return d - delta[:, None], 1.0
        return conservative_shift(d, delta[:, None], self._far_margins[:, None])

    def link_metrics(self, name: str) -> dict:
        """Training metrics of the link's mesh (held-out errors [m])."""
        return dict(self.weights.meshes[self._link(name)[0]].model.metrics)

    # ------------------------------------------------------------------ kinematics
    def _check_q(self, q: np.ndarray) -> tuple[np.ndarray, bool]:
        q = np.asarray(q, dtype=float)
        single = q.ndim == 1
        q2 = q[None] if single else q
        if q2.ndim != 2 or q2.shape[1] != self.nq:
            raise RdfInputError(f"q must have shape ({self.nq},) or (C, {self.nq}) for joints "
                                f"{self.joint_names}, got {q.shape}")
        if not np.all(np.isfinite(q2)):
            raise RdfInputError("q contains NaN or inf")
        return q2, single

    def link_poses(self, q: np.ndarray) -> np.ndarray:
        """X_WL (C, L, 4, 4) of every RDF link for q (C, nq) (or (L, 4, 4) for q (nq,))."""
        q2, single = self._check_q(q)
        x = self.tree.forward(q2)[0][:, self._body]
        return x[0] if single else x

    # ------------------------------------------------------------------ queries
    def query(self, q: np.ndarray, p_W: np.ndarray, gradient_q: bool = False,
              conservative: bool = False) -> RdfQueryResult:
        """Distances of points p_W (P, 3) [m] to every link for q (C, nq) or (nq,).

        Eq. (3.73): p_{c,l,j} = T_l(q_c)^-1 p_j, evaluated for all links, configurations and
        points in one padded batch (Eq. 3.71-3.72). Shapes: distance (C, L, P), gradient_p
        (C, L, P, 3), gradient_q (C, L, P, nq) (if asked; via the joint axes: for a point
        fixed in W, d f / d q_k = -grad_p f . v_k(p), v_k the velocity of the link's
        material point at p per unit q_k). A 1-D q still gives C = 1.

        ``conservative=True``: each link's distance is f_l - delta_l (:attr:`margins`, the
        one-sided safety margin; gradients unchanged); with a far field whose margins are
        calibrated, f_l - delta_l(f_l) (:attr:`far_margins` beyond 3 cm,
        :func:`~.farfield.conservative_shift`; gradients times its slope).
        """
        q2, _ = self._check_q(q)
        if conservative:
            self._margin_vector()
        p = _check_points(p_W, "p_W")
        if len(p) == 0:
            raise RdfInputError("p_W is an empty point cloud (P = 0)")
        X, axis_w, origin_w = (self._forward_one(q2) if len(q2) == 1
                               else self.tree.forward(q2))
        x_wm = X[:, self._body] @ self._X_LM  # (C, L, 4, 4)
        rot, org = x_wm[..., :3, :3], x_wm[..., :3, 3]
        C, L, P = len(q2), len(self._body), len(p)
        # normalised mesh-frame coordinates x = (R^T (p - t) - c) / s (Eq. 3.35, 3.73) of
        # every (link, configuration, point), points last, (3, L, C, P): one BLAS product
        ev = self._pairs
        a = (rot / ev.scales[None, :, None, None]).transpose(3, 1, 0, 2)  # (3, L, C, 3)
        off = (np.einsum("clji,clj->ilc", rot, org) + ev.centers[:, :, None]
               ) / ev.scales[None, :, None]
        x = (a.reshape(3 * L * C, 3) @ p.T).reshape(3, L, C, P)
        x -= off[..., None]
        link = np.repeat(np.arange(L), C * P)  # link-major, as PairEvaluator wants
        d, g_m = ev.evaluate_x(link, x.reshape(3, L * C * P))
        d = d.reshape(L, C, P).transpose(1, 0, 2)
        slope: np.ndarray | float = 1.0
        if conservative:
            d, slope = self._conservative(d)
        # world gradients R g_M, (C, L, P, 3)
        g_w = (rot @ g_m.reshape(3, L, C, P).transpose(2, 1, 0, 3)).transpose(0, 1, 3, 2)
        if not np.isscalar(slope):
            g_w = g_w * np.asarray(slope)[..., None]
        gq = None
        if gradient_q:
            gq = np.zeros((C, L, P, self.nq))
            pw = np.broadcast_to(p, (C, P, 3))
            for li, b in enumerate(self._body):
                cols = self.tree.point_velocity_columns(int(b), pw, axis_w, origin_w)
                gq[:, li] = -np.einsum("cpi,cpik->cpk", g_w[:, li], cols)
        return RdfQueryResult(d, g_w, gq, p, list(self.link_names))

    @property
    def X_LM(self) -> np.ndarray:
        """(L, 4, 4) pose of each link's repaired mesh frame M in its link frame L."""
        return self._X_LM

    @property
    def pairs_evaluated(self) -> int:
        """(link, point) pairs the last compiled :meth:`link_minima` call evaluated (0 on
        the numpy path)."""
        return self._kernel_evals

    def clear_cache(self) -> None:
        """Forget the cached forward kinematics of the last configuration, so that the next
        query recomputes it (what a benchmark of a cold query needs)."""
        self._fk_cache = None

    def link_fields(self, link: np.ndarray, p_M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The link fields alone at flat (link, point) pairs, no kinematics or reductions
        (Table 3.8's measurement): ``link`` (K,) link indices into :attr:`link_names`,
        sorted non-decreasing, ``p_M`` (K, 3) [m] points in that link's mesh frame; returns
        the signed distances (K,) [m] and their mesh-frame gradients (K, 3)."""
        return self._pairs.evaluate(np.asarray(link), np.asarray(p_M, float))

    def _forward_one(self, q1: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """tree.forward for one configuration (1, nq), cached for a repeated q."""
        key = q1.tobytes()
        if self._fk_cache is not None and self._fk_cache[0] == key:
            return self._fk_cache[1]
        out = self.tree.forward(q1)
        self._fk_cache = (key, out, None)
        return out

    def distance(self, q: np.ndarray, p_W: np.ndarray, conservative: bool = False
                 ) -> np.ndarray:
        """f_R (C, P) [m] (Eq. 3.29) for q (C, nq) or (nq,) -> (1, P) (``conservative``:
        of f_l - delta_l, see :meth:`query`)."""
        return self.query(q, p_W, conservative=conservative).min_distance

    def filter_points(self, q: np.ndarray, p_W: np.ndarray, tolerance: float = 0.01
                      ) -> tuple[np.ndarray, np.ndarray]:
        """Self-filter a point cloud: drop the points within ``tolerance`` [m] of the robot's
        zero level set (returns of the robot itself, and points inside it).

        Culled like :meth:`link_minima` (grown by tolerance + CULL_SLACK): only the
        (link, point) pairs near a link's bounding volumes are evaluated, values only;
        the result equals ``query(q, p).min_distance > tolerance``.

        Args:
            q: one configuration (nq,).
            p_W: (P, 3) [m]; P = 0 is allowed here (nothing to filter).
        Returns:
            the kept points (K, 3) and the keep mask (P,).
        """
        q2, _ = self._check_q(q)
        if q2.shape[0] != 1:
            raise RdfInputError("filter_points takes one configuration q (nq,)")
        if not tolerance >= 0:
            raise RdfInputError(f"tolerance must be >= 0, got {tolerance}")
        p = np.asarray(p_W, float)
        if p.size == 0:
            return np.zeros((0, 3)), np.zeros(0, bool)
        p = _check_points(p, "p_W")
        # culled (Sec. 3.3.10): a point outside every link's ball and box grown by
        # tolerance + CULL_SLACK is farther than the tolerance from the robot and is kept
        # without evaluating the field; the others are kept if every candidate link's
        # distance exceeds the tolerance
        sel, y, r2, pair = self._cull(self._frames(q2), p, float(tolerance) + CULL_SLACK)
        keep = np.ones(len(p), bool)
        if len(pair):
            M = len(sel)
            d = self._pairs.values_x(pair // M, y[:, pair], r2[pair])
            keep[sel[pair[d <= tolerance] % M]] = False
        return p[keep], keep

    def project_to_surface(self, q: np.ndarray, p_W: np.ndarray, tol: float = 1e-5,
                           max_iter: int = 30) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Project points onto the robot's zero level set (Eq. 3.69, the SDF as the step).

        Each point is projected onto the surface of the link closest to it at the start,
        p <- p - f_k(p) grad f_k / |grad f_k|^2 (see :func:`~.link.project_to_surface`);
        keeping the link fixed avoids zig-zagging where two links overlap (inside both, the
        minimum of Eq. (3.29) alternates between them). Returns the points (P, 3), their
        final |f_k| (P,) [m] and the link index k (P,).
        """
        q2, _ = self._check_q(q)
        if q2.shape[0] != 1:
            raise RdfInputError("project_to_surface takes one configuration q (nq,)")
        x = _check_points(p_W, "p_W").copy()
        rows = np.arange(len(x))
        link = self.query(q2, x).min_link[0]
        res = np.full(len(x), np.inf)
        for _ in range(max_iter + 1):
            r = self.query(q2, x)
            d, g = r.distance[0, link, rows], r.gradient_p[0, link, rows]
            res = np.abs(d)
            act = res >= tol
            if not act.any():
                break
            gn = np.maximum(np.linalg.norm(g[act], axis=1, keepdims=True), 1e-12)
            x[act] -= d[act, None] * g[act] / gn**2
        return x, res, link


def _check_sources(weights: RobotWeights, urdf: Path, stem: Path) -> None:
    """Raise WeightsMismatchError if a link's current visual mesh is not the trained one."""
    visuals = link_visuals(urdf)
    for name, (i, x_lm) in weights.links.items():
        vis = visuals.get(name)
        if vis is None:
            raise WeightsMismatchError(f"{stem}: link {name!r} has no visual mesh in {urdf}")
        got = geometry_hash(vis.mesh)
        want = weights.meshes[i].source_hash
        if got != want:
            raise WeightsMismatchError(
                f"{stem}: the visual mesh of link {name!r} ({vis.sources}) hashes to "
                f"{got[:12]} but the weights were trained on {want[:12]}; retrain with "
                f"`ura rdf train --robot {weights.robot}`")
        if not np.allclose(vis.X_LM, x_lm, atol=1e-9):
            raise WeightsMismatchError(f"{stem}: the visual origin of link {name!r} changed")
