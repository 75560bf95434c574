"""What the explicit and the online MPC share: the parameter theta and the applied input.

theta is assembled from the blocks of the spec's layout: ``x`` the state (measured, or the
observer's estimate), ``u_prev`` u(k-1) (Delta-u form), ``ref`` the reference at t, ``d``
the observer's disturbance estimate; with a reference preview, ``preview`` the reference at
t + k Ts for k = 1..L, or ``ramp`` the least-squares line (r_0, slope per stage) through the
reference at t + k Ts, k = 1..N (Ts the law's period).  The applied input is u = Cu theta + v_0
(Cu = ``spec.Cu_theta``; v_0 the first move: Delta u in the Delta-u form, u - u_s in the
offset-free u form, u itself in the paper's regulation).  A controller is any object with
``reset()`` and ``__call__(y, t) -> u``; one with an observer also has ``observe(y)``, which the
loop calls at every sample.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from controllers.errors import InvalidInputError, ShapeError
from controllers.mpc import MPCSpec


class MPCLaw:
    """Base of ExplicitMPC and OnlineMPC.

    ``observer``: a :class:`controllers.observer.KalmanObserver` (needed when theta has a
    ``d`` block); ``x`` then comes from its estimate and the measured ``y`` of each call
    only feeds it.  theta is clamped to the spec's box (theta_lb, theta_ub) before the law
    reads it: a state or disturbance estimate beyond the box is read at the box's face.
    """

    def __init__(self, spec: MPCSpec, reference: Callable[[float], np.ndarray] | None = None, *,
                 observer=None, period_s: float | None = None) -> None:
        if period_s is not None and not (math.isfinite(period_s) and period_s > 0):
            raise InvalidInputError(f"period_s must be a positive number of seconds, got {period_s!r}")
        self.spec = spec
        #: the period the law is called at [s] (the closed loop reads it); None: not stated
        self.period_s = period_s
        self.v_op: float | None = None  #: design-model quiescent voltage [V] (controllers.contract)
        self.input_map = None  #: a static map of the held output at every sample (contract.InputMap)
        self.m = int(spec.Bz.shape[1])
        self.layout = spec.layout
        sizes = dict(self.layout)
        self.tracking = spec.delta_u  #: the Delta-u form (u(k-1) in theta)
        self.nx = sizes["x"]
        self.nd = sizes.get("d", 0)
        #: previewed stages (0: the reference at t held over the horizon)
        self.preview_steps = 0
        self.ny = sizes.get("ref", 0)
        if "preview" in sizes or "ramp" in sizes:
            self.ny = self.m  # offset-free tracking: as many set points as inputs
            self.preview_steps = sizes["preview"] // self.ny if "preview" in sizes else spec.N
            if period_s is None:
                raise InvalidInputError("a law with a reference preview needs period_s (the stages' spacing "
                                        "in seconds)")
        if self.ny and reference is None:
            raise InvalidInputError("a tracking MPC needs reference=callable(t) -> y_ref")
        if self.nd and observer is None:
            raise InvalidInputError("an offset-free MPC (theta has a disturbance block) needs an observer")
        if observer is not None and (observer.n != self.nx or observer.nd != self.nd):
            raise ShapeError(f"the observer estimates {observer.n} states and {observer.nd} disturbances; "
                             f"the law's theta has {self.nx} and {self.nd}")
        self.reference = reference
        self.observer = observer
        offset = 0
        self._slices = {}
        for name, size in self.layout:
            self._slices[name] = slice(offset, offset + size)
            offset += size
        #: the law's parameter box: theta is clamped to it (O(p)) before the law reads it
        self.theta_box = (np.asarray(spec.theta_lb, dtype=float), np.asarray(spec.theta_ub, dtype=float))
        self._cu = np.asarray(spec.Cu_theta, dtype=float)  # u = Cu theta + v_0
        self._ramp: np.ndarray | None = None  #: (r_0, slope) = _ramp @ [r_1..r_N] for a ramp law
        if "ramp" in sizes:
            from controllers.mpc import ramp_weights

            self._ramp = np.vstack(ramp_weights(spec.N))
        self._u_prev = np.zeros(self.m)
        if observer is not None:
            self.observe = observer.observe  # the loop feeds every sample straight to the filter
            self.observe_many = observer.observe_many  # ... or the held samples at once

    def reset(self) -> None:
        self._u_prev[:] = 0.0  # in place: the compiled call holds it (controllers.step_kernel)
        if self.observer is not None:
            self.observer.reset()

    def theta(self, y, t: float = 0.0) -> np.ndarray:
        """theta for measurement ``y`` at time ``t`` [s] (with an observer, after feeding it y)."""
        y = np.asarray(y, dtype=float).reshape(-1)
        if not math.isfinite(float(y.sum())):
            raise InvalidInputError(f"measurement must be finite, got {y.tolist()}")
        blocks = []
        if self.observer is not None:
            x, d = self.observer.estimate()
        else:
            if y.size != self.nx:
                raise ShapeError(f"state must have {self.nx} entries, got {y.size}")
            x, d = y, None
        for name, _ in self.layout:
            if name == "x":
                blocks.append(x)
            elif name == "u_prev":
                blocks.append(self._u_prev)
            elif name in ("ref", "preview", "ramp"):
                blocks.append(self.reference_block(t))
            elif name == "d":
                blocks.append(d)
        theta = np.concatenate(blocks) if len(blocks) > 1 else np.array(blocks[0], dtype=float)
        lo, hi = self.theta_box
        return np.minimum(np.maximum(theta, lo, out=theta), hi, out=theta)

    def _reference(self, t: float) -> np.ndarray:
        assert self.reference is not None  # checked at construction
        # contiguous, so the compiled call reads it as it was compiled for (controllers.step_kernel)
        ref = np.ascontiguousarray(self.reference(t), dtype=float).reshape(-1)
        if ref.size != self.ny:
            raise ShapeError(f"reference must have {self.ny} entries, got {ref.size}")
        return ref

    def reference_block(self, t: float) -> np.ndarray:
        """theta's reference block at ``t``: the set point now, the set points of the coming
        stages row by row (``preview``), or the ramp's (r_0, slope) through them; float64 and
        C-contiguous (the compiled call reads it as such)."""
        if not self.preview_steps:
            return self._reference(t)
        window = self.preview(t)
        return (window if self._ramp is None else self._ramp @ window).reshape(-1)

    def preview(self, t: float) -> np.ndarray:
        """The reference at the coming stages, t + k period_s for k = 1..preview_steps (rows)."""
        assert self.period_s is not None  # checked at construction
        return np.array([self._reference(t + k * self.period_s) for k in range(1, self.preview_steps + 1)])

    def _apply(self, first_move: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """The input u = Cu_z theta + v_0; keeps u(k-1) and tells the observer."""
        u = self._cu @ theta + first_move
        self._u_prev[:] = u
        if self.observer is not None:
            self.observer.set_input(u)
        return u.copy()
