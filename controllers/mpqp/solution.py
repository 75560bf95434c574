"""ExplicitSolution: the partition, its piecewise-affine law, point location and storage.

Regions are stored flat (all half-spaces stacked, with offsets) so that the
sequential search of the paper is one matrix product, and so that saving is a
handful of arrays.  Saved files are ``np.savez_compressed`` archives with a JSON
manifest inside (schema version, SHA-256 of the problem and of every array,
package versions); loading verifies all of it.
"""

from __future__ import annotations

from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from controllers import artifact
from controllers.errors import ArtifactError, InvalidInputError, ShapeError
from controllers.mpqp.partition import from_objects, region_violations
from controllers.mpqp.problem import MPQP, OPTIONAL
from controllers.mpqp.region import CriticalRegion
from controllers.tolerances import GAP_TOL, LOCATE_TOL, NEAREST_TIE

if TYPE_CHECKING:
    from controllers.mpqp.tree import SearchTree

SCHEMA = "heli-twin.mpqp-solution/4"  # 4: per-row kind (the facets' certificate)
PROBLEM_ARRAYS = ("H", "F", "G", "W", "E", "theta_lb", "theta_ub")


class ExplicitSolution:
    """The explicit solution U*(theta) = F_i theta + g_i on CR_i = {A_i theta <= b_i}."""

    ARRAYS = ("A", "b", "kind", "offsets", "F", "g", "active", "active_len", "center", "radius")
    A: np.ndarray  #: every region's unit rows, stacked (``offsets`` say whose)
    b: np.ndarray
    kind: np.ndarray  #: per row: the constraint behind it (>= 0) or -1 - k for multiplier k
    offsets: np.ndarray  #: region i's rows are ``offsets[i]:offsets[i + 1]``
    F: np.ndarray  #: the laws U = F[i] theta + g[i]
    g: np.ndarray
    active: np.ndarray  #: each region's active set, padded with -1
    active_len: np.ndarray
    center: np.ndarray  #: Chebyshev centres
    radius: np.ndarray  #: Chebyshev radii

    def __init__(self, prob: MPQP, regions: list[CriticalRegion] | None = None, *,
                 arrays: dict[str, np.ndarray] | None = None, info: dict | None = None) -> None:
        self.problem = prob
        self.info = dict(info or {})
        if arrays is None:
            arrays = self._flatten(prob, regions or [])
        for name in self.ARRAYS:
            setattr(self, name, arrays[name])
        self._region_of_row = np.repeat(np.arange(len(self)), np.diff(self.offsets))
        self._tree: SearchTree | None = None

    @staticmethod
    def _flatten(prob: MPQP, regions: list[CriticalRegion]) -> dict[str, np.ndarray]:
        return from_objects(regions, prob.n, prob.p)

    # --- queries ---------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.offsets) - 1

    def region(self, i: int) -> dict:
        """Region ``i`` as a dict of its half-spaces, law, active set and interior point."""
        lo, hi = self.offsets[i], self.offsets[i + 1]
        return {"A": self.A[lo:hi], "b": self.b[lo:hi], "kind": self.kind[lo:hi], "F": self.F[i],
                "g": self.g[i],
                "active": tuple(int(k) for k in self.active[i, :self.active_len[i]]),
                "center": self.center[i], "radius": float(self.radius[i])}

    def _theta(self, theta) -> np.ndarray:
        try:
            t = np.asarray(theta, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise InvalidInputError(f"theta must be {self.problem.p} numbers") from None
        if t.size != self.problem.p:
            raise ShapeError(f"theta must have {self.problem.p} entries, got {np.shape(theta)}")
        if not np.all(np.isfinite(t)):
            raise InvalidInputError(f"theta must be finite, got {t.tolist()}")
        return t

    def violations(self, theta) -> np.ndarray:
        """Largest violation of each region's half-spaces at theta (<= 0: inside)."""
        return region_violations(self.A, self.b, self._region_of_row, len(self), self._theta(theta))

    def in_box(self, t: np.ndarray, tol: float = 1e-12) -> bool:
        return bool(np.all(t >= self.problem.theta_lb - tol) and np.all(t <= self.problem.theta_ub + tol))

    def locate_sequential(self, theta) -> int:
        """The paper's direct search: the first region holding theta, or -1."""
        t = self._theta(theta)
        if not self.in_box(t):
            return -1
        inside = np.nonzero(self.violations(t) <= LOCATE_TOL)[0]
        return int(inside[0]) if inside.size else -1

    def locate(self, theta) -> int:
        """Index of a region holding theta (search tree when built, else sequential), or -1."""
        if self._tree is not None:
            t = self._theta(theta)
            return max(self._tree.evaluate(t)[0], -1)
        return self.locate_sequential(theta)

    def nearest(self, theta) -> tuple[int, float]:
        """The region whose half-spaces theta violates least, and that violation.

        Regions whose violations differ by less than NEAREST_TIE (round-off: often they share
        the violated row) are tied, and the lowest index wins, so that the result does not
        depend on the order of floating-point operations (generated C code picks the same).
        """
        v = self.violations(theta)
        least = float(v.min())
        i = int(np.argmax(v <= least + NEAREST_TIE))
        return i, float(v[i])

    def evaluate(self, theta) -> np.ndarray | None:
        """U*(theta), or None where the QP is infeasible (theta outside every region).

        Within GAP_TOL of the partition (unit-norm rows) the nearest region's law is
        returned, so points a hair outside the feasible set still get a law that
        violates the constraints by at most that order.
        """
        t = self._theta(theta)
        i = self.locate(t)
        if i < 0:
            if not self.in_box(t) or len(self) == 0:
                return None
            i, viol = self.nearest(t)
            if viol > GAP_TOL:
                return None
        return self.F[i] @ t + self.g[i]

    def plot_slice(self, dims, fixed=None, ax=None, **kwargs):
        """The 2-D slice of the partition through ``fixed`` (default: the box centre) in the two
        parameters ``dims``, regions coloured by first-move law (see controllers.mpqp.plot)."""
        from controllers.mpqp.plot import plot_slice

        return plot_slice(self, dims, fixed, ax, **kwargs)

    def build_tree(self, **kwargs):
        """Build (and keep) the binary search tree used by :meth:`locate`."""
        from controllers.mpqp.tree import SearchTree

        self._tree = SearchTree.build(self, **kwargs)
        return self._tree

    @property
    def tree(self):
        return self._tree

    @cached_property
    def digest(self) -> str:
        """SHA-256 of the partition and its laws (what a search tree's indices refer to)."""
        return artifact.array_digest({k: getattr(self, k) for k in ("A", "b", "offsets", "F", "g")})

    # --- storage ---------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write the solution (atomically) with its problem and a verified manifest; ``.npz``
        is added to ``path`` when it has another suffix."""
        path = npz_path(path)
        arrays = {name: getattr(self, name) for name in self.ARRAYS}
        parts = PROBLEM_ARRAYS + tuple(k for k in OPTIONAL if getattr(self.problem, k) is not None)
        arrays.update({f"problem_{k}": getattr(self.problem, k) for k in parts})
        info = {k: v for k, v in self.info.items() if isinstance(v, (int, float, str, bool))}
        return artifact.write(path, SCHEMA, arrays, "explicit solution", problem_sha256=self.problem.digest,
                              n_regions=len(self), problem_parts=list(parts),
                              shape={"n": self.problem.n, "p": self.problem.p, "q": self.problem.q},
                              info=info, versions=artifact.versions("heli-twin", "numpy", "proxsuite",
                                                                    "highspy"))

    @classmethod
    def load(cls, path: str | Path, problem: MPQP | None = None) -> ExplicitSolution:
        """Load a saved solution; refuse a corrupted file, another schema, or another problem."""
        path = npz_path(path)
        manifest, arrays = artifact.read(path, SCHEMA, "explicit solution")
        parts = manifest.get("problem_parts", list(PROBLEM_ARRAYS))
        if not set(PROBLEM_ARRAYS) <= set(parts) or not set(parts) <= set(PROBLEM_ARRAYS + OPTIONAL):
            raise ArtifactError(f"{path} is corrupted (its problem has the parts {parts})")
        missing = [k for k in cls.ARRAYS + tuple(f"problem_{k}" for k in parts) if k not in arrays]
        if missing:
            raise ArtifactError(f"{path} is corrupted (arrays {missing} are missing)")
        stored_prob = MPQP(**{k: arrays.pop(f"problem_{k}") for k in parts})
        if stored_prob.digest != manifest.get("problem_sha256"):
            raise ArtifactError(f"{path} is corrupted (problem checksum mismatch)")
        if problem is not None and problem.digest != stored_prob.digest:
            raise ArtifactError(f"{path} holds the solution of another problem (sha256 "
                                f"{stored_prob.digest[:12]} vs {problem.digest[:12]}); solve this one")
        return cls(problem or stored_prob, arrays=arrays, info=manifest.get("info", {}))


def npz_path(path: str | Path) -> Path:
    """``path`` with the ``.npz`` suffix that ``np.savez`` would add (so save and load agree)."""
    path = Path(path)
    return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")
