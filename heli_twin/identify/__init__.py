"""Make the twin the user's rig: the excitation experiment, logs, and the fit of the parameters.

* :mod:`heli_twin.identify.experiment`: what the rig runs (``heli-twin excite``), and its rehearsal
  on the twin;
* :mod:`heli_twin.identify.logs`: reading and checking logs (CSV, NPZ, MATLAB v5);
* :mod:`heli_twin.identify.fit`: the multiple-shooting fit (``heli-twin identify``);
* :mod:`heli_twin.identify.rigid`: the twin's rigid-body dynamics in closed form (numba).
"""
