"""A steady-state Kalman filter for offset-free control: state and disturbance.

The model, at the sample period of the sensors (not the controller's period):

    x+ = A x + B u + B_d d + w,   [d; h]+ = A_d [d; h] + w_d,   y = C x + v

with w, w_d, v white (covariances ``Qw`` over the augmented state [x, d, h], ``Rv``).  d is
the disturbance the law reads (its theta block); by default it is constant (A_d = I, a random
walk) and there is no h.  A disturbance of known shape adds hidden states h and their
dynamics (``disturbance_dynamics``): an oscillator at a known frequency makes the estimate
follow a sinusoid without lag (the internal-model principle), where a random walk lags it.
The filter keeps the filtered estimate a = [x^, d^, h^] after each sample:

    a_k = Phi a_{k-1} + Gamma u_{k-1} + L y_k,   Phi = (I - L C_a) A_a,  Gamma = (I - L C_a) B_a

where u_{k-1} is the input held over the last sample (the controller's zero-order hold).
Samples are buffered and folded in one product per batch (at the end of :meth:`observe_many`,
at :meth:`estimate`, or when a hold's length ``block`` of them is buffered), which equals the
sample-by-sample recursion to round-off.

``lead`` samples: d^ (and h^) are the disturbance model's prediction that far ahead, from the
filtered estimate (the filter runs in those coordinates, see :meth:`KalmanObserver._lead_coordinates`).
A law that holds its input for a period compensates the disturbance it will meet over the
hold; for a random walk the prediction is the estimate itself.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_discrete_are

from controllers.errors import InvalidInputError, ShapeError


class KalmanObserver:
    """Estimates [x, d] (and the hidden states h) of the model above from samples of y (all or
    ``outputs`` of them)."""

    def __init__(self, A, B, Bd, C, Qw, Rv, *, outputs=None, block: int = 1,
                 disturbance_dynamics=None, lead: int = 0) -> None:
        A, B, Bd, C = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, Bd, C))
        n, m = B.shape
        nd = Bd.shape[1]
        ny = C.shape[0]
        if A.shape != (n, n) or Bd.shape[0] != n or C.shape[1] != n:
            raise ShapeError(f"KalmanObserver needs A {n}x{n}, B_d and C with {n} rows/columns; "
                             f"got A {A.shape}, "
                             f"B_d {Bd.shape}, C {C.shape}")
        Ad = np.eye(nd) if disturbance_dynamics is None else np.atleast_2d(
            np.asarray(disturbance_dynamics, dtype=float))
        nw = Ad.shape[0] - nd  # hidden states of the disturbance model
        if Ad.shape[0] != Ad.shape[1] or nw < 0 or not np.all(np.isfinite(Ad)):
            raise ShapeError(f"disturbance_dynamics must be a finite square matrix over [d, h], at least "
                             f"{nd}x{nd} (d has {nd} entries), got shape {Ad.shape}")
        na = n + nd + nw
        Aa = np.block([[A, Bd, np.zeros((n, nw))], [np.zeros((nd + nw, n)), Ad]])
        Ba = np.vstack([B, np.zeros((nd + nw, m))])
        Ca = np.hstack([C, np.zeros((ny, nd + nw))])
        Qw, Rv = np.asarray(Qw, dtype=float), np.asarray(Rv, dtype=float)
        if Qw.shape != (na, na) or Rv.shape != (ny, ny):
            raise ShapeError(f"Qw must be {na}x{na} and Rv {ny}x{ny}, got {Qw.shape} and {Rv.shape}")
        obs = np.vstack([Ca @ np.linalg.matrix_power(Aa, k) for k in range(na)])
        if np.linalg.matrix_rank(obs) < na:
            raise InvalidInputError("the disturbance model is not observable from y: [[A - I, B_d], [C, 0]] "
                                    "needs full column rank (use at most as many disturbances as outputs)")
        P = solve_discrete_are(Aa.T, Ca.T, Qw, Rv)  # predicted error covariance
        self.L = P @ Ca.T @ np.linalg.inv(Ca @ P @ Ca.T + Rv)  #: the Kalman gain (filtered form)
        ImLC = np.eye(na) - self.L @ Ca
        self.Phi, self.Gamma = ImLC @ Aa, ImLC @ Ba
        self.lead = _lead_samples(lead)  #: samples ahead the disturbance estimate is predicted
        if self.lead and not np.array_equal(Ad, np.eye(nd + nw)):  # a random walk predicts itself
            self._lead_coordinates(np.linalg.matrix_power(Ad, self.lead), n)
        self.n, self.nd, self.m, self.ny = n, nd, m, ny
        self.nw = nw  #: hidden states of the disturbance model (after d in the estimate)
        self.na = na  #: entries of the estimate [x^, d^, h^]
        self.outputs = None if outputs is None else np.asarray(outputs, dtype=int)
        self._pinv_c = np.linalg.pinv(C)
        self._block = max(1, int(block))
        # powers for one block: a_n = Phi^n a_0 + S_n u + sum_j Phi^(n-j) L y_j
        powers = [np.eye(na)]
        for _ in range(self._block):
            powers.append(self.Phi @ powers[-1])
        self._pow = np.array(powers)
        pow_l = np.array([p @ self.L for p in powers[:-1]])[::-1]  # row j: Phi^(block-1-j) L
        #: [Phi^(block-1) L, ..., Phi L, L] side by side: the last k samples fold in one product
        self._gain_row = np.ascontiguousarray(pow_l.transpose(1, 0, 2).reshape(na, self._block * ny))
        self._sum_g = np.cumsum(np.array([p @ self.Gamma for p in powers[:-1]]), axis=0)
        self._buf = np.empty((self._block, ny))
        self.pending = 0  #: samples buffered and not folded in yet
        self._a = np.zeros(na)
        self._u = np.zeros(m)
        self._started = False

    def _lead_coordinates(self, Ad_lead: np.ndarray, n: int) -> None:
        """Run the filter in the coordinates z = T a, T = diag(I, A_d^lead): its [d, h] block is
        then the disturbance model's prediction ``lead`` samples ahead, so d^ is the disturbance
        the law will meet over its hold, not the one it met (a random walk's prediction is
        itself).  The same filter (Phi_z = T Phi T^-1, Gamma_z = T Gamma, L_z = T L): every
        caller that reads the estimate, compiled ones and the C export included, reads the
        prediction without a change."""
        if np.linalg.cond(Ad_lead) > 1e12:
            raise InvalidInputError("lead: the disturbance model's transition over the lead is singular, "
                                    "so the filter cannot run on its prediction; use lead=0")
        T = np.eye(self.Phi.shape[0])
        T[n:, n:] = Ad_lead
        Ti = np.linalg.inv(T)
        self.Phi, self.Gamma, self.L = T @ self.Phi @ Ti, T @ self.Gamma, T @ self.L

    def reset(self) -> None:
        self._a[:] = 0.0  # in place: a compiled caller holds these arrays (see fold_arrays)
        self._u[:] = 0.0
        self.pending = 0
        self._started = False

    def _pick(self, y) -> np.ndarray:
        y = np.asarray(y, dtype=float).reshape(-1)
        if self.outputs is not None:
            y = y[self.outputs]
        if y.size != self.ny:
            raise ShapeError(f"the observer reads {self.ny} outputs, got {y.size}")
        return y

    def observe(self, y) -> None:
        """One sample of the measurement (taken after the input set by :meth:`set_input` was held)."""
        y = self._pick(y)
        if not self._started:  # the first sample: at rest at the measured outputs, no disturbance
            self._a[:self.n] = self._pinv_c @ y
            self._started = True
            return
        if self.pending == self._block:
            self._fold()
        self._buf[self.pending] = y
        self.pending += 1

    def observe_many(self, ys) -> None:
        """Samples ``ys`` (k rows, oldest first; all outputs or the ``outputs`` columns): the same
        as k calls of :meth:`observe` (to round-off), folded in at once."""
        ys = np.asarray(ys, dtype=float)
        if ys.ndim != 2:
            raise ShapeError(f"observe_many takes a k x outputs array, got shape {ys.shape}")
        if self.outputs is not None and ys.shape[1] != self.ny:
            ys = ys[:, self.outputs]
        if ys.shape[1] != self.ny:
            raise ShapeError(f"the observer reads {self.ny} outputs, got {ys.shape[1]}")
        start = 0
        if not self._started and len(ys):
            self.observe(ys[0])
            start = 1
        while start < len(ys):
            if self.pending == self._block:
                self._fold()
            take = min(self._block - self.pending, len(ys) - start)
            self._buf[self.pending:self.pending + take] = ys[start:start + take]
            self.pending += take
            start += take
        # fold the held samples in now, as a filter running at every sample would have: the law's
        # call then folds only its own sample
        self._fold()

    def set_input(self, u) -> None:
        """The input applied from now on (relative to the model's operating point)."""
        self._fold()
        self._u[:] = np.asarray(u, dtype=float).reshape(self.m)

    def _fold(self) -> None:
        k = self.pending
        if k:
            ys = self._buf[:k].reshape(-1)
            self._a[:] = self._pow[k] @ self._a + self._sum_g[k - 1] @ self._u + \
                self._gain_row[:, (self._block - k) * self.ny:] @ ys
            self.pending = 0

    def step(self, y) -> None:
        """The sample-by-sample recursion (the reference for :meth:`observe`)."""
        self._fold()
        y = self._pick(y)
        if not self._started:
            self.observe(y)
            return
        self._a[:] = self.Phi @ self._a + self.Gamma @ self._u + self.L @ y

    def adopt(self, a: np.ndarray, u: np.ndarray, buf: np.ndarray) -> None:
        """Keep the state in the caller's arrays from now on (their current values copied in):
        ``a`` (na = n + nd + nw), ``u`` (m), ``buf`` (block x ny), float64.  A compiled caller then reads and
        folds them in place (:mod:`controllers.step_kernel`)."""
        a[:], u[:], buf[:] = self._a, self._u, self._buf
        self._a, self._u, self._buf = a, u, buf

    def fold_arrays(self) -> tuple[np.ndarray, ...]:
        """(a, u, buf, powers, sum_gamma, gain_row): the filter's state (a = [x^, d^, h^], the held input
        u, the buffered samples), updated in place for the filter's life, and the matrices of one
        fold (see :meth:`_fold`), for a compiled caller that folds and reads the estimate in one
        call (:mod:`controllers.step_kernel`): it folds the first :attr:`pending` rows of ``buf``
        and sets :attr:`pending` to 0."""
        return self._a, self._u, self._buf, self._pow, self._sum_g, self._gain_row

    def estimate(self) -> tuple[np.ndarray, np.ndarray]:
        """(x^, d^) after the last sample (d^: the disturbance the law reads, without h^)."""
        self._fold()
        return self._a[:self.n].copy(), self._a[self.n:self.n + self.nd].copy()


def _lead_samples(lead) -> int:
    if isinstance(lead, bool) or not isinstance(lead, (int, np.integer)) or lead < 0:
        raise InvalidInputError(f"lead must be a whole number of samples >= 0, got {lead!r}")
    return int(lead)
