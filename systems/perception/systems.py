"""Drake systems of the camera pipeline (thesis Sec. 4.5).

    station camera.point_cloud (PointCloud, world) ─► ReflectionInjector ─► CloudPipeline ─►
        environment cloud "points_W" ((K, 3) numpy [m]) ─► collision-avoidance task

:class:`CloudPipeline` runs :func:`~.filters.filter_cloud` at the camera rate (a periodic
unrestricted update), so the 1 kHz controller reads a held cloud and never triggers a render.
:class:`LcmPointCloudReceiver` turns ``lcmt_point_cloud`` messages into the same PointCloud
port on hardware.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.perception import BaseField, Fields, PointCloud
from pydrake.systems.framework import (
    BasicVector,
    Context,
    LeafSystem,
    State,
)

from .filters import CloudFilterParams, CloudFilterReport, filter_cloud
from .lcm_cloud import decode_point_cloud
from .reflections import ReflectionModel, ReflectionParams

__all__ = ["CloudPipeline", "LcmPointCloudReceiver", "ReflectionInjector", "to_point_cloud"]

_REPORT_FIELDS = [f.name for f in CloudFilterReport.__dataclass_fields__.values()]


def to_point_cloud(points: np.ndarray) -> PointCloud:
    """A Drake PointCloud (xyz only) holding (P, 3) points."""
    p = np.asarray(points, float).reshape(-1, 3)
    cloud = PointCloud(p.shape[0], Fields(BaseField.kXYZs))
    if p.shape[0]:
        cloud.mutable_xyzs()[:] = p.T
    return cloud


def _declare_q_inputs(system: LeafSystem, robots: Sequence[Any]) -> dict[str, Any]:
    return {r.name: system.DeclareVectorInputPort(f"{r.name}.q", r.rdf.nq) for r in robots}


class ReflectionInjector(LeafSystem):
    """Adds seeded spurious clusters near the robots' surfaces to a camera cloud.

    Inputs: ``point_cloud_W`` (PointCloud [m], world); ``<robot>.q`` per robot [rad].
    Outputs: ``point_cloud_W`` (the input plus the clusters); ``spurious_W`` ((S, 3) numpy).
    Frame k = round(t / period) seeds the clusters, so reruns give identical clouds.
    """

    def __init__(self, robots: Sequence[Any], params: ReflectionParams, period: float) -> None:
        super().__init__()
        self.model = ReflectionModel(robots, params)
        self.period = float(period)
        self._cloud_in = self.DeclareAbstractInputPort("point_cloud_W",
                                                       AbstractValue.Make(PointCloud(0)))
        self._q = _declare_q_inputs(self, robots)
        self.DeclareAbstractOutputPort("point_cloud_W", lambda: AbstractValue.Make(PointCloud(0)),
                                       self._calc_cloud)
        self.DeclareAbstractOutputPort("spurious_W",
                                       lambda: AbstractValue.Make(np.zeros((0, 3))),
                                       self._calc_spurious)

    def _spurious(self, context: Context) -> np.ndarray:
        qs = [np.asarray(port.Eval(context)) for port in self._q.values()]
        return self.model.sample(qs, int(round(context.get_time() / self.period)))

    def _calc_spurious(self, context: Context, output: AbstractValue) -> None:
        output.set_value(self._spurious(context))

    def _calc_cloud(self, context: Context, output: AbstractValue) -> None:
        raw = np.asarray(self._cloud_in.Eval(context).xyzs()).T
        output.set_value(to_point_cloud(np.concatenate([raw, self._spurious(context)])))


class CloudPipeline(LeafSystem):
    """Camera cloud -> environment cloud, at the camera rate (thesis Sec. 4.5 pipeline).

    Inputs: ``point_cloud_W`` (PointCloud [m], world frame; NaN rows = missing returns);
      ``<robot>.q`` per robot [rad] (its RDF joints).
    Outputs: ``points_W`` ((K, 3) numpy [m]): the filtered environment cloud;
      ``raw_W`` ((P, 3) numpy): the finite input points (for drawing);
      ``report`` (7,): CloudFilterReport counts (raw, finite, downsampled, cropped,
      outliers_removed, self_removed, kept).
    State: abstract (points, raw, report), updated at initialization and every ``period`` [s].

    Args: robots: objects with ``name``, ``rdf`` (RobotRdf) and ``X_WB`` (4, 4)
    (``ura.systems.rdf.system.RdfRobot``); params: CloudFilterParams; period [s].
    """

    def __init__(self, robots: Sequence[Any], params: CloudFilterParams | None = None,
                 period: float = 0.1) -> None:
        super().__init__()
        if not period > 0:
            raise ValueError(f"CloudPipeline period must be > 0, got {period}")
        self.robots = list(robots)
        self.period = float(period)
        self.params = params or CloudFilterParams()
        self.params.validate()
        self._cloud_in = self.DeclareAbstractInputPort("point_cloud_W",
                                                       AbstractValue.Make(PointCloud(0)))
        self._q = _declare_q_inputs(self, self.robots)
        empty = (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(len(_REPORT_FIELDS)))
        self._state = self.DeclareAbstractState(AbstractValue.Make(empty))
        self.DeclareAbstractOutputPort(
            "points_W", lambda: AbstractValue.Make(np.zeros((0, 3))),
            lambda c, out: out.set_value(c.get_abstract_state(0).get_value()[0]),
            prerequisites_of_calc={self.abstract_state_ticket(self._state)})
        self.DeclareAbstractOutputPort(
            "raw_W", lambda: AbstractValue.Make(np.zeros((0, 3))),
            lambda c, out: out.set_value(c.get_abstract_state(0).get_value()[1]),
            prerequisites_of_calc={self.abstract_state_ticket(self._state)})
        self.DeclareVectorOutputPort(
            "report", len(_REPORT_FIELDS),
            lambda c, out: out.SetFromVector(c.get_abstract_state(0).get_value()[2]),
            prerequisites_of_calc={self.abstract_state_ticket(self._state)})
        self.DeclareInitializationUnrestrictedUpdateEvent(self._update)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)

    @staticmethod
    def report_fields() -> list[str]:
        return list(_REPORT_FIELDS)

    def _update(self, context: Context, state: State) -> None:
        raw = np.asarray(self._cloud_in.Eval(context).xyzs(), float).T
        qs = [np.asarray(port.Eval(context), float) for port in self._q.values()]
        points, report = filter_cloud(raw, self.robots, qs, self.params)
        finite = raw[np.all(np.isfinite(raw), axis=1)]
        counts = np.array([getattr(report, f) for f in _REPORT_FIELDS], float)
        state.get_mutable_abstract_state(0).set_value((points, finite, counts))


class LcmPointCloudReceiver(LeafSystem):
    """``lcmt_point_cloud`` (the abstract output of an ``LcmSubscriberSystem``) -> PointCloud.

    Input: ``lcmt_point_cloud``. Output: ``point_cloud_W`` (PointCloud [m]; empty until the
    first message arrives). A malformed message raises (never a silently wrong cloud).
    """

    def __init__(self) -> None:
        super().__init__()
        from drake import lcmt_point_cloud

        self._msg = self.DeclareAbstractInputPort("lcmt_point_cloud",
                                                  AbstractValue.Make(lcmt_point_cloud()))
        self.DeclareAbstractOutputPort("point_cloud_W", lambda: AbstractValue.Make(PointCloud(0)),
                                       self._calc)
        self.DeclareVectorOutputPort("utime", 1, self._calc_utime)

    def _calc(self, context: Context, output: AbstractValue) -> None:
        msg = self._msg.Eval(context)
        output.set_value(to_point_cloud(decode_point_cloud(msg)))

    def _calc_utime(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, float(self._msg.Eval(context).utime))
