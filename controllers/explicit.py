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

from controllers.errors import ArtifactError, InvalidInputError
from controllers.law import MPCLaw
from controllers.mpc import MPCSpec
from controllers.mpqp import ExplicitSolution, SearchTree, npz_path, solve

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
        if self.tree is not None:  # load the compiled kernel now, not inside the loop's first call
            self.tree.evaluate(0.5 * (self.theta_box[0] + self.theta_box[1]))
        self.offline_time_s = time.perf_counter() - t0
        self.outside_count = 0
        self._warned = False

    # --- offline -----------------------------------------------------------------------
    def _load_or_solve(self, progress) -> tuple[ExplicitSolution, bool]:
        cache = self.cache_path
        if cache is not None and cache.exists():
            try:
                return ExplicitSolution.load(cache, problem=self.problem), True
            except ArtifactError as exc:
                log.warning("ignoring cached solution: %s", exc)
        sol = solve(self.problem, progress=progress, **self._limits)
        if cache is not None:
            sol.save(cache)
        return sol, False

    def use_tree(self) -> SearchTree:
        """Locate regions with the search tree from now on (loaded from the cache or built)."""
        if self.tree is None:
            self.tree = self._load_or_build_tree()
        self.search = "tree"
        return self.tree

    def _load_or_build_tree(self) -> SearchTree:
        path = None if self.cache_path is None else self.cache_path.with_suffix(".tree.npz")
        sol = self.solution
        if path is not None and path.exists():
            try:
                tree = SearchTree.load(path, sol, self.m)
                sol._tree = tree
                return tree
            except ArtifactError as exc:
                log.warning("rebuilding the search tree: %s", exc)
        tree = sol.build_tree(m=self.m)
        if path is not None:
            tree.save(path, sol)
        return tree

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
            self._outside(i)
            return u.copy(), -1
        lo, hi = self.theta_box
        theta = np.minimum(np.maximum(theta, lo), hi)
        r = sol.locate_sequential(theta)
        if r >= 0:
            return self._law(theta, r), r
        i, _ = sol.nearest(theta)
        self._outside(i)
        return self._law(theta, i), -1

    def _outside(self, i: int) -> None:
        self.outside_count += 1
        if not self._warned:
            self._warned = True
            warnings.warn(f"theta lies in no critical region (outside the law's feasible set); using the "
                          f"nearest region's law (region {i})", RuntimeWarning, stacklevel=4)

    def _law(self, theta: np.ndarray, r: int) -> np.ndarray:
        """The first move of region ``r``'s law at theta (the tree's kernel when there is a tree)."""
        if self.tree is not None:
            return self.tree.law_at(theta, r)
        sol = self.solution
        return sol.F[r, :self.m] @ theta + sol.g[r, :self.m]

    def __call__(self, x, t: float = 0.0) -> np.ndarray:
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
