"""The cutter at the hose workflow's ports (``ura.systems.hose.workflow``).

The workflow asks for a cut with a level, ``cutter_command`` (1,) (1 while it wants the cut),
and reads ``cutter_status`` (2,) = [state, device code] with the states CUTTER_IDLE 0, BUSY 1,
DONE 2, FAULT 3 and the device code = :class:`~ura.systems.hose.cutter.CutterSystem`'s fault
code (``CUTTER_FAULT_NAMES``). :class:`CutterWorkflowAdapter` sits between the two:

* a rising edge of the request adds one to the cut counter of CutterSystem's ``command`` and
  remembers the cuts done so far; the state is BUSY until the cutter reports one more cut and
  idle, then DONE (held while the request stays high), IDLE once the request drops;
* the blade's target is the park position (clear of the hose, default 2 mm from the endstop),
  so the cut stroke starts there and returns there; homing is CutterSystem's ``home_on_start``;
* any fault of the cutter (stall, endstop, link) is FAULT with its code, latched until the
  request drops and the cutter is healthy again.

:func:`add_cutter` adds CutterSystem + the adapter, ready to wire to the workflow.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import Context, DiagramBuilder, DiscreteValues, LeafSystem

from .cutter import CutterBackend, CutterSystem

CUTTER_IDLE, CUTTER_BUSY, CUTTER_DONE, CUTTER_FAULT = range(4)  # = workflow.CUTTER_*


class CutterWorkflowAdapter(LeafSystem):
    """Request level -> cut counter; cutter status -> workflow state (module docstring).

    Inputs: ``cutter_command`` (1,) (> 0.5: cut wanted), ``status`` (6,) (CutterSystem's).
    Outputs: ``command`` (4,) (to CutterSystem), ``cutter_status`` (2,) = [state, code].
    Discrete state (5,): [cut counter, cuts at the request, state, request at the last tick,
    device code]. Args: park [m] blade target (NaN: none); period [s].
    """

    def __init__(self, park: float = 0.002, period: float = 0.05) -> None:
        super().__init__()
        self._park = float(park)
        self._req = self.DeclareVectorInputPort("cutter_command", 1)
        self._st = self.DeclareVectorInputPort("status", 6)
        self._x = self.DeclareDiscreteState(5)
        self.DeclarePeriodicDiscreteUpdateEvent(float(period), 0.0, self._update)
        dep = {self.xd_ticket()}
        self.DeclareVectorOutputPort("command", 4, lambda c, o: o.SetFromVector(
            [self._park, c.get_discrete_state(self._x).value()[0], 0.0, 0.0]),
            prerequisites_of_calc=dep)
        self.DeclareVectorOutputPort("cutter_status", 2, lambda c, o: o.SetFromVector(
            c.get_discrete_state(self._x).value()[[2, 4]]), prerequisites_of_calc=dep)

    def _update(self, context: Context, xd: DiscreteValues) -> None:
        x = np.array(context.get_discrete_state(self._x).value())
        req = float(self._req.Eval(context)[0]) > 0.5 if self._req.HasValue(context) else False
        st = np.asarray(self._st.Eval(context), float)
        busy, fault, cuts = st[2] > 0.5, int(round(st[3])), st[4]
        rising = req and x[3] < 0.5
        state = int(x[2])
        if fault:
            state, x[4] = CUTTER_FAULT, float(fault)
        elif state == CUTTER_FAULT and not req:
            state, x[4] = CUTTER_IDLE, 0.0
        if state != CUTTER_FAULT:
            if rising:
                x[0] += 1.0
                x[1] = cuts
                state = CUTTER_BUSY
            elif state == CUTTER_BUSY and cuts > x[1] + 0.5 and not busy:
                state = CUTTER_DONE
            elif state == CUTTER_DONE and not req:
                state = CUTTER_IDLE
        x[2], x[3] = float(state), 1.0 if req else 0.0
        xd.get_mutable_vector(self._x).SetFromVector(x)


def add_cutter(builder: DiagramBuilder, backend: CutterBackend, park: float = 0.002,
               period: float = 0.05, name: str = "cutter"
               ) -> tuple[CutterSystem, CutterWorkflowAdapter]:
    """CutterSystem(backend) + adapter, wired to each other; connect the adapter's
    ``cutter_command`` input and ``cutter_status`` output to the workflow."""
    if not (math.isnan(park) or park >= 0.0):
        raise ValueError(f"park position must be >= 0 [m] or NaN, got {park!r}")
    cut = builder.AddNamedSystem(name, CutterSystem(backend, period=period))
    ad = builder.AddNamedSystem(f"{name}.adapter", CutterWorkflowAdapter(park, period))
    builder.Connect(ad.GetOutputPort("command"), cut.GetInputPort("command"))
    builder.Connect(cut.GetOutputPort("status"), ad.GetInputPort("status"))
    return cut, ad


__all__ = ["CUTTER_BUSY", "CUTTER_DONE", "CUTTER_FAULT", "CUTTER_IDLE", "CutterWorkflowAdapter",
           "add_cutter"]
