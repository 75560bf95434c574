"""ExplicitMPC: the MPC law as a lookup table, built offline by the mpQP solver (paper 3.1-3.2).

Online it clamps theta into the law's box (O(p)), locates its region (search tree, or the
paper's sequential search) and applies u = f_i theta + g_i.  Where no region holds it (a law
whose feasible set is not the whole box), it uses the law of the nearest region of the leaf
the tree reached (a bounded search; the sequential search scans every region) and says so:
``outside_count`` counts those calls and the first one of each run raises a RuntimeWarning.
"""

from __future__ import annotations

import logging
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from controllers import build_lock
from controllers.errors import ArtifactError, InvalidInputError, ShapeError
from controllers.law import MPCLaw
from controllers.mpc import MPCSpec
from controllers.mpqp import ExplicitSolution, SearchTree, npz_path, solve
from controllers.step_kernel import NOT_FINITE, FastStep

log = logging.getLogger(__name__)
SEARCHES = ("tree", "sequential")


class ExplicitMPC(MPCLaw):
    """Explicit MPC for ``spec``; the solution is cached at ``cache`` (an .npz path) if given."""

    def __init__(self, spec: MPCSpec, reference: Callable[[float], np.ndarray] | None = None, *,
                 cache: str | Path | None = None, cache_dir: str | Path | None = None,
                 search: str = "tree", progress: bool | None = None, period_s: float | None = None,
                 observer=None, limits: dict | None = None) -> None:
        super().__init__(spec, reference, observer=observer, period_s=period_s)
        self._limits = dict(limits or {})  # max_regions, time_limit_s of a fresh solve
        if search not in SEARCHES:
            raise InvalidInputError(f"search must be one of {SEARCHES}, got {search!r}")
        if cache is not None and cache_dir is not None:
            raise InvalidInputError("give cache (a file) or cache_dir (a folder), not both")
        self.search = search
        self.problem = spec.condense()
        if cache_dir is not None:
            cache = Path(cache_dir) / f"mpqp-{self.problem.digest[:24]}.npz"
        #: where the solution is cached (``.npz`` added as ``save`` adds it), or None
        self.cache_path = None if cache is None else npz_path(cache)
        t0 = time.perf_counter()
        self.solution, self.from_cache = self._load_or_solve(progress)
        #: the search tree (built or loaded now for search="tree"; see :meth:`use_tree`)
        self.tree: SearchTree | None = self._load_or_build_tree() if search == "tree" else None
        self._fast: FastStep | None = None  #: the compiled call (controllers.step_kernel), with the tree
        #: whether a call with the tree goes through the compiled call (False: :meth:`call_python`)
        self.compiled_call = True
        if self.tree is not None:  # load the compiled kernels now, not inside the loop's first call
            self.tree.evaluate(0.5 * (self.theta_box[0] + self.theta_box[1]))
            self._set_fast()
        self.offline_time_s = time.perf_counter() - t0
        self.outside_count = 0
        self._warned = False

    # --- offline -----------------------------------------------------------------------
    def _load_or_solve(self, progress) -> tuple[ExplicitSolution, bool]:
        if self.cache_path is None:
            return solve(self.problem, progress=progress, **self._limits), False

        def solved(path):
            sol = solve(self.problem, progress=progress, **self._limits)
            sol.save(path)
            return sol

        # another process may be solving it: wait for it, then load (controllers.build_lock)
        return build_lock.load_or_build(self.cache_path, self._cached_solution, solved)

    def _cached_solution(self, cache) -> ExplicitSolution | None:
        if not cache.exists():
            return None
        try:
            return ExplicitSolution.load(cache, problem=self.problem)
        except ArtifactError as exc:
            log.warning("ignoring cached solution: %s", exc)
            return None

    def use_tree(self) -> SearchTree:
        """Locate regions with the search tree from now on (loaded from the cache or built)."""
        if self.tree is None:
            self.tree = self._load_or_build_tree()
            self._set_fast()
        self.search = "tree"
        return self.tree

    def _set_fast(self) -> None:
        """The compiled controller call over the tree, loaded now (where theta's blocks allow)."""
        assert self.tree is not None
        if not FastStep.supports(self.layout):
            return
        self._fast = FastStep(self.layout, self.observer, self.theta_box, self._cu, self._u_prev, self.tree)
        self._u_prev = self._fast.u_prev  # one array, which both paths update in place
        self._fast.warm(np.zeros(self.nx if self.observer is None else 1))

    def _load_or_build_tree(self) -> SearchTree:
        sol = self.solution
        if self.cache_path is None:
            return sol.build_tree(m=self.m)

        def built(path):
            tree = sol.build_tree(m=self.m)
            tree.save(path, sol)
            return tree

        return build_lock.load_or_build(self.cache_path.with_suffix(".tree.npz"), self._cached_tree, built)[0]

    def _cached_tree(self, path) -> SearchTree | None:
        if not path.exists():
            return None
        try:
            tree = SearchTree.load(path, self.solution, self.m)
        except ArtifactError as exc:
            log.warning("rebuilding the search tree: %s", exc)
            return None
        self.solution._tree = tree
        return tree

    def __getstate__(self):
        state = self.__dict__.copy()
        # the compiled call's working array holds the observer's state and u(k-1) as views,
        # which a copy (pickle, deepcopy) would part: it is built again on the other side
        state["_fast"] = None
        return state

    def __setstate__(self, state) -> None:
        self.__dict__.update(state)
        if self.tree is not None:
            self._set_fast()

    @property
    def n_regions(self) -> int:
        return len(self.solution)

    # --- online ------------------------------------------------------------------------
    def reset(self) -> None:
        super().reset()
        self.outside_count = 0
        self._warned = False

    def first_move(self, theta: np.ndarray) -> tuple[np.ndarray, int]:
        """(first m entries of U*, region index) at theta; region -1 = nearest region's law."""
        sol = self.solution
        if self.search == "tree":
            assert self.tree is not None  # search "tree" always has one (see use_tree)
            r, u = self.tree.evaluate(theta)
            if r >= 0:
                return u.copy(), r
            i = self.tree.fallback
            if i < 0:
                raise InvalidInputError(f"theta must be finite, got {np.asarray(theta).tolist()}")
            self._outside(i, stacklevel=5)
            return u.copy(), -1
        lo, hi = self.theta_box
        theta = np.minimum(np.maximum(theta, lo), hi)
        r = sol.locate_sequential(theta)
        if r >= 0:
            return self._law(theta, r), r
        i, _ = sol.nearest(theta)
        self._outside(i, stacklevel=5)
        return self._law(theta, i), -1

    def _outside(self, i: int, stacklevel: int) -> None:
        """Count a call outside every region; the first of a run warns (``stacklevel``: the
        frames up to the caller of __call__)."""
        self.outside_count += 1
        if not self._warned:
            self._warned = True
            warnings.warn(f"theta lies in no critical region (outside the law's feasible set); using the "
                          f"nearest region's law (region {i})", RuntimeWarning, stacklevel=stacklevel)

    def _law(self, theta: np.ndarray, r: int) -> np.ndarray:
        """The first move of region ``r``'s law at theta (the tree's kernel when there is a tree)."""
        if self.tree is not None:
            return self.tree.law_at(theta, r)
        sol = self.solution
        return sol.F[r, :self.m] @ theta + sol.g[r, :self.m]

    def __call__(self, x, t: float = 0.0) -> np.ndarray:
        """The input for measurement ``x`` at time ``t`` [s]: one compiled call over the tree
        (:mod:`controllers.step_kernel`), else :meth:`call_python`; the same input to round-off."""
        fast = self._fast
        if fast is None or not self.compiled_call or self.search != "tree":
            return self.call_python(x, t)
        y = np.ascontiguousarray(x, dtype=np.float64)
        if y.ndim != 1:
            y = y.reshape(-1)
        ob = self.observer
        if ob is None:
            if y.size != self.nx:
                raise ShapeError(f"state must have {self.nx} entries, got {y.size}")
            count = -1
        else:
            count = ob.pending
        ref = self.reference_block(t) if self.ny else fast.no_ref
        # float64 and C-contiguous, y above and ref by reference_block: the types it was compiled for
        code = fast.call(y, ref, count, *fast.args)
        if code < 0:
            self._fast_error(code, y)
        elif ob is not None:
            ob.pending = 0
        return fast.out.copy()

    def _fast_error(self, code: int, y: np.ndarray) -> None:
        if code == NOT_FINITE:
            raise InvalidInputError(f"measurement must be finite, got {y.tolist()}")
        if self.observer is not None:
            self.observer.pending = 0
        if code == -1:
            raise InvalidInputError("theta must be finite: the observer's estimate is not")
        assert self.tree is not None
        self.tree.fallback = -2 - code
        self._outside(-2 - code, stacklevel=4)

    def call_python(self, x, t: float = 0.0) -> np.ndarray:
        """The controller call step by step in numpy: theta, the region, the law, the input (the
        reference of the compiled call)."""
        theta = self.theta(x, t)
        du, _ = self.first_move(theta)
        return self._apply(du, theta)

    def evaluate_batch(self, thetas) -> np.ndarray:
        """First moves at many theta (rows); NaN rows where theta lies in no region."""
        thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
        out = np.full((thetas.shape[0], self.m), np.nan)
        tree = self.use_tree() if self.tree is None else self.tree
        for k, th in enumerate(thetas):
            r, u = tree.evaluate(np.ascontiguousarray(th))
            if r >= 0:
                out[k] = u
        return out
