"""LeafSystems of the tactile stack (math in taxels.py, features.py, calibration.py).

:class:`TactileSensor`: a pressure-field description in, ADC frames out at a configurable rate
(<= 500 Hz) with seeded noise (thesis Sec. 1.1).

:class:`TactileEstimator`: ADC frames in, tactile features (Eq. 1.2-1.5, Sec. 1.4.4) and the
calibrated Hertz estimates (normal force, contact half-width; Eq. 1.17-1.19) out.

Both only declare ports, state and events and call the pure math, so their outputs equal the
pure functions' (tests/test_tactile_systems.py).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np
from pydrake.common.value import AbstractValue, Value
from pydrake.systems.framework import (
    BasicVector,
    Context,
    DiscreteValues,
    LeafSystem,
    ValueProducer,
)

from .calibration import HertzForceModel
from .features import TactileFeatures, centroid, tactile_features
from .taxels import TOF_NO_TARGET, TaxelArrayModel, TaxelArrayParams, TaxelReadout


class TactileSensor(LeafSystem):
    """Simulated optoelectronic taxel array (taxels.TaxelArrayModel).

    Input ports:
      pressure_field: abstract (Python object) pad-frame pressure field of the current
        instant: a ``hertz.HertzLineContact`` (scalar force), ``taxels.ContactSamples`` (e.g. a
        hydroelastic contact surface expressed in the pad frame), a callable p(x, y) [Pa], or
        None (no contact). Unconnected = no contact.
      tof_distance (2x6 pad only): (1,) [m] distance to the nearest target ahead of the pad
        (NaN = none). Unconnected = no target.
    Output port:
      tactile_counts: (N,) or (N + 1,) ADC counts as doubles: taxels row-major (0..4095), then
        for the 2x6 pad the ToF channel [mm] (65535 = no target), the layout of
        ``serial_frames.py``.
    Discrete state: (n_channels + 1,) = the last frame and the index of the next frame. A
      periodic update every 1/rate [s] (first at t = 0) samples frame k with the noise of
      ``taxels.frame_noise(seed, [k])``, so the output at t = k / rate equals
      ``TaxelArrayModel(params).frames(field, frame_index0=k)``; before the first update the
      frame is the noise-free unloaded one.

    Args:
      params: TaxelArrayParams (pad variant, transfer, noise, seed, rate_hz).
      rate_hz: [Hz] overrides params.rate_hz (<= 500).
    """

    def __init__(self, params: TaxelArrayParams | None = None,
                 rate_hz: float | None = None) -> None:
        super().__init__()
        params = params or TaxelArrayParams()
        if rate_hz is not None:
            params = replace(params, rate_hz=float(rate_hz))  # validated by the dataclass
        self._params = params
        self._rate = float(params.rate_hz)
        self._model = TaxelArrayModel(self._params)
        n = self._model.n_channels
        self._field = self.DeclareAbstractInputPort("pressure_field", Value[object](None))
        self._tof = (self.DeclareVectorInputPort("tof_distance", 1)
                     if self._params.has_tof else None)
        x0 = np.append(self._model.frames(None, math.nan, noise=False)[0], 0.0)
        self._xd = self.DeclareDiscreteState(BasicVector(x0.astype(float)))
        self.DeclareVectorOutputPort("tactile_counts", n, self._calc_counts,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / self._rate, 0.0, self._sample)

    @property
    def model(self) -> TaxelArrayModel:
        return self._model

    @property
    def rate_hz(self) -> float:
        return self._rate

    def _sample(self, context: Context, discrete_state: DiscreteValues) -> None:
        x = context.get_discrete_state(self._xd).value()
        k = int(round(x[-1]))
        field_ = self._field.Eval(context) if self._field.HasValue(context) else None
        tof = math.nan
        if self._tof is not None and self._tof.HasValue(context):
            tof = float(self._tof.Eval(context)[0])
        frame = self._model.frames(field_, tof, frame_index0=k)[0]
        discrete_state.set_value(self._xd, np.append(frame, k + 1).astype(float))

    def _calc_counts(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._xd).value()[:-1])


class TactileEstimator(LeafSystem):
    """Tactile features and calibrated Hertz estimates of one pad (direct feedthrough).

    Input port:
      tactile_counts: (N,) or (N + 1,) ADC counts (the TactileSensor / serial frame layout).
    Output ports (all vectors; NaN where undefined without contact):
      normal_force: (1,) [N] Eq. 1.2 from the taxel pressure map.
      centroid: (2,) [m] Eq. 1.3 in the pad frame.
      mean_pressure: (1,) [Pa] Eq. 1.5 over the active taxels.
      cable_angle: (1,) [rad] about the pad normal (0 = along the pad y axis), Sec. 1.4.4.
      cable_offset: (1,) [m] lateral offset of the cable line.
      hertz_normal_force: (1,) [N] inverse of the calibrated Hertz model on mean_pressure
        (NaN without a model; 0 without contact).
      contact_half_width: (1,) [m] Eq. 1.18 at that force (needs E*: see calibration.py).
      in_contact: (1,) 1.0 if any taxel is active.
      tof_distance (2x6 pad only): (1,) [m] (NaN = no target).
    Bad frames (NaN, negative, above full scale, saturated taxels unless the readout allows
    them) raise ValueError during evaluation: a controller must stop, not guess.

    Args:
      readout: TaxelReadout (params of the board, pressure map, baseline, thresholds).
      hertz: calibrated model (``CalibrationTable.model(radius)``), or None.
      line_method: "auto", "regression" or "tls" (features.line_fit).
    """

    def __init__(self, readout: TaxelReadout | None = None,
                 hertz: HertzForceModel | None = None, line_method: str = "auto") -> None:
        super().__init__()
        self._readout = readout or TaxelReadout()
        self._hertz = hertz
        self._line_method = line_method
        n = self._readout.n_channels
        self._u = self.DeclareVectorInputPort("tactile_counts", n)
        self._cache = self.DeclareCacheEntry(
            description="tactile features",
            value_producer=ValueProducer(allocate=Value[object](None).Clone,
                                         calc=self._calc_features),
            prerequisites_of_calc={self.input_port_ticket(self._u.get_index())})
        deps = {self._cache.ticket()}
        for name, size, fn in (
            ("normal_force", 1, lambda f: [f["F"]]),
            ("centroid", 2, lambda f: f["c"]),
            ("mean_pressure", 1, lambda f: [f["p"]]),
            ("cable_angle", 1, lambda f: [f["angle"]]),
            ("cable_offset", 1, lambda f: [f["offset"]]),
            ("hertz_normal_force", 1, lambda f: [f["F_hertz"]]),
            ("contact_half_width", 1, lambda f: [f["a"]]),
            ("in_contact", 1, lambda f: [f["contact"]]),
        ):
            self.DeclareVectorOutputPort(name, size, self._writer(fn),
                                         prerequisites_of_calc=deps)
        if self._readout.params.has_tof:
            self.DeclareVectorOutputPort("tof_distance", 1, self._writer(lambda f: [f["tof"]]),
                                         prerequisites_of_calc=deps)

    @property
    def readout(self) -> TaxelReadout:
        return self._readout

    def _writer(
        self, fn: Callable[[dict[str, object]], object]
    ) -> Callable[[Context, BasicVector], None]:
        def calc(context: Context, output: BasicVector) -> None:
            output.SetFromVector(np.asarray(fn(self._cache.Eval(context)), float))
        return calc

    def _calc_features(self, context: Context, value: AbstractValue) -> None:
        counts = np.asarray(self._u.Eval(context))
        f: TactileFeatures = tactile_features(counts, self._readout, on_no_contact="nan",
                                              line_method=self._line_method)
        contact = bool(f.in_contact[0])
        p = float(f.mean_pressure[0])
        if self._hertz is None:
            F_h = a = math.nan
        elif not contact:
            F_h = a = 0.0
        else:
            F_h = float(self._hertz.force(p))
            a = float(self._hertz.half_width(F_h))
        tof = math.nan
        if self._readout.params.has_tof:
            raw = counts[self._readout.n_taxels]
            tof = math.nan if raw >= TOF_NO_TARGET else float(raw) * 1e-3
        value.set_value({
            "F": float(f.normal_force[0]), "c": f.centroid[0], "p": p,
            "angle": float(f.angle[0]), "offset": float(f.offset[0]), "F_hertz": F_h, "a": a,
            "contact": 1.0 if contact else 0.0, "tof": tof,
        })


class CentroidEstimator(LeafSystem):
    """The tactile centroid of Eq. 1.3 from ADC counts, exactly as ``TactileEstimator``'s
    ``centroid`` output (weights = activations of the active taxels, ``tactile_features``)
    without its line fit and Hertz outputs (5x cheaper: the hose cell's batch applications run
    100 cells).

    Input ``tactile_counts`` (N,); output ``centroid`` (2,) [m] pad frame (NaN: no contact).
    """

    def __init__(self, readout: TaxelReadout) -> None:
        super().__init__()
        self._ro = readout
        self._pos = readout.positions
        self._u = self.DeclareVectorInputPort("tactile_counts", readout.n_channels)
        self.DeclareVectorOutputPort("centroid", 2, self._calc)

    def _calc(self, context: Context, output: BasicVector) -> None:
        counts = np.asarray(self._u.Eval(context))[None]
        act = self._ro.activation(counts)
        w = np.where(self._ro.active_mask(act), act, 0.0)
        output.SetFromVector(centroid(w, self._pos, on_no_contact="nan", min_weight=0.0)[0])


class TactileFrameMonitor(LeafSystem):
    """Latches a fault code when a taxel frame is bad (NaN / inf / outside 0..4095 counts).

    Input: ``tactile_counts`` (N,) (the TactileSensor / serial frame layout; only the first
    ``n_taxels`` channels are checked, a ToF channel may be anything). Output: ``fault`` (1,):
    0 while every frame was good, ``code`` from the first bad frame on (latched in discrete
    state, checked every ``period`` [s]); wire it to the gripper's fault input
    (``ura.systems.hardware.hande_sim.HandESimGripper``) so a broken sensor opens the gripper
    to its safe state instead of letting a controller guess.
    """

    def __init__(self, n_channels: int, n_taxels: int | None = None, period: float = 0.002,
                 code: float = 1.0, full_scale: float = 4095.0) -> None:
        super().__init__()
        self._n = int(n_taxels if n_taxels is not None else n_channels)
        self._fs, self._code = float(full_scale), float(code)
        self._u = self.DeclareVectorInputPort("tactile_counts", int(n_channels))
        self._x = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(float(period), 0.0, self._check)
        self.DeclareVectorOutputPort("fault", 1, lambda c, o: o.SetFromVector(
            c.get_discrete_state(self._x).value()), prerequisites_of_calc={self.xd_ticket()})

    def _check(self, context: Context, state: DiscreteValues) -> None:
        x = context.get_discrete_state(self._x).value()
        if x[0] > 0:
            return
        v = np.asarray(self._u.Eval(context), float)[: self._n]
        if not np.all(np.isfinite(v)) or np.any(v < 0) or np.any(v > self._fs):
            state.set_value(self._x, [self._code])
