"""The explicit MPC's controller call as one compiled call, allocating nothing.

The observer's fold, theta, the clamp into the law's box, the search tree, the law and the
applied input, in :func:`step`.

In the closed loop the twin steps for a whole hold between two controller calls, so each call
starts with cold caches: the Python path of :class:`controllers.explicit.ExplicitMPC` (about
twenty small numpy operations) then takes 60-120 us per call, against a few us warm.  One
call into compiled code that allocates nothing touches far less, and a call of few arguments
less again (numba's dispatcher types and unpacks each one: a cold call of 19 arrays cost 8-10 us
more than one of 6 in the loop).  So :class:`FastStep` packs what the call reads into two
static arrays and one working array that the observer's state and the law's u(k-1) live in
(:meth:`KalmanObserver.adopt`), :func:`step` takes eight arguments, and the law calls the
compiled version's entry point past the dispatcher (:func:`entry_point`).  It gives the same
input as the Python path to round-off (its sums run in another order).
``ExplicitMPC.__call__`` calls :func:`step` (``FastStep.call``) with a :class:`FastStep`'s
arguments whenever it searches with the tree (in its own frame: a cold call pays for each
Python frame); the Python path stays as the reference (``ExplicitMPC.call_python``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from controllers.errors import InvalidInputError
from controllers.mpqp import evaluate_into
from controllers.tolerances import ROW_TOL as TOL  # the search tree's row slack (SearchTree.evaluate)

#: theta's sources, per entry (``slots``): >= 0 an entry of the state (the observer's [x^, d^],
#: or y without an observer); U_PREV - k the applied input u(k-1)[k]; REF - k the reference
#: argument's entry k (the set point now, or the previewed set points row by row)
U_PREV, REF = -1, -1_000_000
NOT_FINITE = -100  #: the kernel's code for a measurement with NaN or inf
#: the reference blocks of theta, of which a law has one: "ref" (the set point now), "preview"
#: (the set points of its coming stages) or "ramp" (the line through them): the kernel's
#: reference argument holds it
REF_BLOCKS = ("ref", "preview", "ramp")
BLOCKS = ("x", "d", "u_prev", *REF_BLOCKS)  #: the blocks of theta that :func:`step` assembles


#: the header of the static ints: sizes, then the offsets of each part in the static reals and
#: in the working array (see FastStep)
#: (ONE: the one-sample recursion [Phi | Gamma | L], row by row, beside the box and cu)
P, M, NA, NY, BLOCK, BOX, CU, POW, SUM_G, GAIN, SLOTS, A, U_OBS, BUF, U_PREV_AT, OUT, SCRATCH, ONE = range(18)
HEADER = 18


@njit(cache=True)
def _fold(work, count, sr, si, scratch):  # pragma: no cover - compiled
    """a <- Phi^k a + S_k u + [Phi^(k-1) L .. L] y_1..k for the k = ``count`` buffered samples
    (KalmanObserver._fold, loop by loop).  One sample (the loop's call: the held ones are folded
    before it) reads one compact block, [Phi | Gamma | L] row by row, instead of rows of three
    arrays far apart: on cold caches each distant row is a miss."""
    na, m, ny, block = si[NA], si[M], si[NY], si[BLOCK]
    a, u, buf = si[A], si[U_OBS], si[BUF]
    if count == 1:
        width = na + m + ny
        for r in range(na):
            row = si[ONE] + r * width
            v = 0.0
            for c in range(na):
                v += sr[row + c] * work[a + c]
            for c in range(m):
                v += sr[row + na + c] * work[u + c]
            for c in range(ny):
                v += sr[row + na + m + c] * work[buf + c]
            scratch[r] = v
        for r in range(na):
            work[a + r] = scratch[r]
        return
    pw = si[POW] + count * na * na
    sg = si[SUM_G] + (count - 1) * na * m
    gain = si[GAIN]
    off = (block - count) * ny
    for r in range(na):
        v = 0.0
        for c in range(na):
            v += sr[pw + r * na + c] * work[a + c]
        for c in range(m):
            v += sr[sg + r * m + c] * work[u + c]
        row = gain + r * block * ny + off
        for k in range(count * ny):
            v += sr[row + k] * work[buf + k]
        scratch[r] = v
    for r in range(na):
        work[a + r] = scratch[r]


@njit(cache=True)
def step(y, ref, count, work, sr, si, tree_f, tree_g):  # pragma: no cover - compiled
    """One controller call: the tree's code (see ``evaluate_into``), or NOT_FINITE for a bad y.
    ``count``: the observer's buffered samples (folded here), -1 without an observer (theta's x
    is then y).  u = Cu theta + v_0 goes to the working array's ``out``, and becomes u(k-1) and
    the observer's held input.  ``sr``, ``si``: the static reals and ints; ``tree_f``,
    ``tree_g``: the search tree's flat arrays."""
    s = 0.0
    for i in range(y.shape[0]):
        s += y[i]
    if not (s - s == 0.0):
        return NOT_FINITE
    p, m = si[P], si[M]
    scratch = work[si[SCRATCH]:]
    if count > 0:
        _fold(work, count, sr, si, scratch)
    half = (p + 1) // 2
    theta = scratch[:p]
    clamped = scratch[p:3 * p]  # theta clamped, then its coordinates in the tree's rows' span
    even = scratch[3 * p:3 * p + half]
    odd = scratch[3 * p + half:3 * p + 2 * half]
    first = scratch[3 * p + 2 * half:3 * p + 2 * half + m]
    a, u_prev, box = si[A], si[U_PREV_AT], si[BOX]
    for i in range(p):
        k = si[HEADER + i]
        if k >= 0:
            v = y[k] if count < 0 else work[a + k]
        elif k > REF:
            v = work[u_prev + U_PREV - k]
        else:
            v = ref[REF - k]
        lo, hi = sr[box + i], sr[box + p + i]  # the law's box (MPCLaw.theta's clamp)
        theta[i] = lo if v < lo else (hi if v > hi else v)
    code = evaluate_into(theta, tree_f, tree_g, TOL, first, clamped, even, odd)
    cu, out, u_obs = si[CU], si[OUT], si[U_OBS]
    for j in range(m):
        v = first[j]
        for i in range(p):
            v += sr[cu + j * p + i] * theta[i]
        work[out + j] = v
        work[u_prev + j] = v
        if count >= 0:
            work[u_obs + j] = v
    return code


def entry_point(dispatcher, args: tuple):
    """The compiled version of ``dispatcher`` for ``args``' types, called without the dispatcher.

    A cold call (the loop steps the twin for a whole hold between two controller calls, and a
    shared machine's cache is gone by then) spends 5-10 us in numba's dispatcher alone: typing
    each argument and looking the version up.  The version's entry point skips both.  It unboxes
    its arguments as that version's types without checking their layout, so its callers pass
    exactly those types.  Where numba keeps no such version (a numba that no longer exposes
    ``overloads``), the dispatcher itself."""
    try:
        sig = tuple(dispatcher.typeof_pyval(a) for a in args)
        return dispatcher.overloads[sig].entry_point
    except (AttributeError, KeyError, TypeError):  # pragma: no cover - another numba's internals
        return dispatcher


class FastStep:
    """The compiled controller call of one explicit law with a search tree (see the module).

    ``layout``: theta's blocks (name, size); ``observer``: a KalmanObserver or None (theta's x is
    then y), whose state moves into this call's working array (:meth:`KalmanObserver.adopt`);
    ``box``: (theta_lb, theta_ub); ``cu``: u = cu theta + v_0; ``u_prev``: the law's u(k-1)
    (its values: the law keeps :attr:`u_prev`, a view of the working array, from now on);
    ``tree``: the SearchTree."""

    def __init__(self, layout, observer, box, cu: np.ndarray, u_prev: np.ndarray, tree) -> None:
        slots: list[int] = []
        for name, size in layout:
            if name == "x":
                slots += range(size)
            elif name == "d":
                slots += range(observer.n, observer.n + size)
            elif name == "u_prev":
                slots += [U_PREV - k for k in range(size)]
            elif name in REF_BLOCKS:
                if any(k <= REF for k in slots):
                    raise InvalidInputError("theta holds both the set point and its preview: the compiled "
                                            "call reads one reference array")
                slots += [REF - k for k in range(size)]
            else:
                raise InvalidInputError(f"the compiled call assembles theta of the blocks {BLOCKS}, not "
                                        f"{name!r}; check FastStep.supports(layout) first")
        p, m = len(slots), int(u_prev.shape[0])
        cu = np.ascontiguousarray(cu, dtype=np.float64)
        if observer is None:
            na, ny, block = 0, 1, 1
            parts = [np.zeros(0)] * 4
        else:
            _, _, buf, powers, sum_g, gain_row = observer.fold_arrays()
            na, (block, ny) = powers.shape[1], buf.shape
            one = np.hstack([powers[1], sum_g[0], gain_row[:, (block - 1) * ny:]])  # [Phi | Gamma | L]
            parts = [one.ravel(), powers.ravel(), sum_g.ravel(), gain_row.ravel()]
        reals = [np.concatenate(box).astype(np.float64), cu.ravel(), *parts]
        starts = np.concatenate([[0], np.cumsum([r.size for r in reals])]).astype(np.int64)
        sizes = [na, m, block * ny, m, m, max(na, 4 * p + 2) + m]  # a, u_obs, buf, u_prev, out, scratch
        at = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        header = [p, m, na, ny, block, starts[0], starts[1], *starts[3:6], 0, *at[:6], starts[2]]
        header[SLOTS] = HEADER
        self.static_reals = np.ascontiguousarray(np.concatenate(reals))
        self.static_ints = np.ascontiguousarray(np.concatenate([header, slots]), dtype=np.int64)
        self.work = np.zeros(int(at[-1]))
        self.tree_f, self.tree_g = tree.flat
        self.observer = observer
        if observer is not None:
            observer.adopt(self.work[at[0]:at[1]], self.work[at[1]:at[2]],
                           self.work[at[2]:at[3]].reshape(block, ny))
        self.u_prev = self.work[at[3]:at[4]]  #: the law's u(k-1), in the working array
        self.u_prev[:] = u_prev
        self.out = self.work[at[4]:at[5]]  #: the input of the last call (a buffer: copy it to keep it)
        self.no_ref = np.zeros(0)
        #: ``step``'s arguments after (y, ref, count), in its order
        self.args = (self.work, self.static_reals, self.static_ints, self.tree_f, self.tree_g)
        #: what runs :func:`step`: the dispatcher until :meth:`warm`, then its compiled entry
        #: point (the caller passes y and ref as float64 C-contiguous vectors, count an int)
        self.call = step

    @staticmethod
    def supports(layout) -> bool:
        """Whether theta of ``layout`` is built of blocks this call assembles (x, d, u_prev, ref)."""
        return all(name in BLOCKS for name, _ in layout)

    def warm(self, y: np.ndarray) -> None:
        """Load (or compile) the kernel for a measurement like ``y`` and a reference of theta's
        reference slots, on a copy of the working array: no state changes.  Then :attr:`call` is
        the compiled version's own entry point."""
        n_ref = int(np.sum(self.static_ints[HEADER:] <= REF))
        head = (y, np.zeros(n_ref) if n_ref else self.no_ref, -1 if self.observer is None else 0)
        step(*head, self.work.copy(), *self.args[1:])
        self.call = entry_point(step, (*head, *self.args))
