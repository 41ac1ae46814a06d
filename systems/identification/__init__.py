"""Real2Sim (thesis Sec. 3.2): joint friction, dynamic parameter identification, digital twin.

Modules (pure math beside thin Drake systems; imported on use):

* :mod:`.friction`: the sigmoid joint friction of Eq. 3.18 (+ static term) and the
  ``JointFriction`` LeafSystem for a plant's applied generalized force.
* :mod:`.data`: recorded trajectories (CSV / npz, the Panda's ``lcmt_panda_status`` LCM logs).
* :mod:`.regressor`: the linear-in-parameters regressor from Drake's inverse dynamics, base
  parameters.
* :mod:`.excitation`: Fourier excitation, the hidden-parameter "real" robot.
* :mod:`.identify`: Eq. 3.17 by (a) differential evolution, (b) base-parameter least squares
  with variable projection; :mod:`.restarts`: DE restarts, serial or on Ray.
* :mod:`.twin_math`, :mod:`.twin`: the digital twin of a velocity-controlled arm (Sec. 3.2.3)
  against an emulated robot over LCM.
* :mod:`.plots`: the figures.
"""
