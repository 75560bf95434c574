"""2-D slices of a partition: polygons of the regions and a figure of them.

The slice through ``fixed`` in parameters ``dims = (i, j)`` is {theta : theta_k = fixed_k for
k not in dims}; each region cuts it in a convex polygon, found by clipping the box's rectangle
with the region's half-planes (Sutherland-Hodgman).  Regions are coloured by their first-move
law (regions sharing a law share a colour), boundaries drawn, and the first move's entry ``u``
optionally drawn as contour lines.
"""

from __future__ import annotations

import numpy as np

from controllers.errors import InvalidInputError
from controllers.mpqp.firstmove import share_laws


def _clip(poly: np.ndarray, a: np.ndarray, b: float) -> np.ndarray:
    """The part of convex polygon ``poly`` (vertices in order) with a'x <= b."""
    if len(poly) == 0:
        return poly
    out = []
    s = poly @ a - b
    for k in range(len(poly)):
        p, q, sp, sq = poly[k], poly[(k + 1) % len(poly)], s[k], s[(k + 1) % len(poly)]
        if sp <= 0:
            out.append(p)
        if (sp < 0 < sq) or (sq < 0 < sp):
            out.append(p + (q - p) * (sp / (sp - sq)))
    return np.array(out).reshape(-1, 2)


def area(poly: np.ndarray) -> float:
    """Area of a polygon (vertices in order), shoelace formula."""
    if len(poly) < 3:
        return 0.0
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * abs(float(x @ np.roll(y, -1) - y @ np.roll(x, -1)))


def check_slice(sol, dims, fixed) -> tuple[tuple[int, int], np.ndarray]:
    """The two parameter indices ``dims`` to plot and the full parameter point ``fixed`` fills in;
    InvalidInputError when either does not fit the solution."""
    p = sol.problem.p
    try:
        i, j = (int(d) for d in dims)
    except (TypeError, ValueError):
        raise InvalidInputError(f"dims must be two parameter indices, got {dims!r}") from None
    if not (0 <= i < p and 0 <= j < p) or i == j:
        raise InvalidInputError(f"dims must be two different indices in 0..{p - 1}, got {dims!r}")
    lb, ub = sol.problem.theta_lb, sol.problem.theta_ub
    fixed = 0.5 * (lb + ub) if fixed is None else np.asarray(fixed, dtype=float).reshape(-1)
    if fixed.size != p or not np.all(np.isfinite(fixed)):
        raise InvalidInputError(f"fixed must be {p} finite numbers, got {fixed!r}")
    return (i, j), fixed


def slice_polygons(sol, dims, fixed=None) -> list[tuple[int, np.ndarray]]:
    """(region index, polygon) of every region that cuts the slice with positive area."""
    (i, j), fixed = check_slice(sol, dims, fixed)
    lb, ub = sol.problem.theta_lb, sol.problem.theta_ub
    rect = np.array([[lb[i], lb[j]], [ub[i], lb[j]], [ub[i], ub[j]], [lb[i], ub[j]]])
    others = np.ones(sol.problem.p, dtype=bool)
    others[[i, j]] = False
    out = []
    for r in range(len(sol)):
        lo, hi = sol.offsets[r], sol.offsets[r + 1]
        a, b = sol.A[lo:hi], sol.b[lo:hi] - sol.A[lo:hi][:, others] @ fixed[others]
        poly = rect
        for row in range(hi - lo):
            poly = _clip(poly, a[row, [i, j]], b[row])
            if len(poly) < 3:
                break
        if area(poly) > 0:
            out.append((r, poly))
    return out


def plot_slice(sol, dims, fixed=None, ax=None, *, m: int | None = None, contour: int | None = None,
               names: tuple[str, str] | None = None, scale=(1.0, 1.0), title: str | None = None):
    """Draw the slice (see the module); ``contour``: the first-move entry drawn as contour lines;
    ``scale`` multiplies the axes' values (e.g. rad -> deg at the edge).  Returns the axes."""
    from matplotlib.collections import PolyCollection
    from matplotlib.figure import Figure

    (i, j), fixed = check_slice(sol, dims, fixed)
    m = sol.problem.n if m is None else int(m)
    if ax is None:
        ax = Figure(figsize=(6, 5)).subplots()
    polys = slice_polygons(sol, (i, j), fixed)
    full = np.concatenate([sol.F[:, :m, :], sol.g[:, :m, None]], axis=2)
    _, law_id = share_laws(full, sol.problem.theta_lb, sol.problem.theta_ub)  # as the C export shares
    colours = np.random.default_rng(0).permutation(max(int(law_id.max(initial=0)) + 1, 1))
    sx, sy = scale
    verts = [poly * [sx, sy] for _, poly in polys]
    import matplotlib

    cmap = matplotlib.colormaps["tab20"]
    faces = [cmap(colours[law_id[r]] % 20 / 19.0) for r, _ in polys]
    ax.add_collection(PolyCollection(verts, facecolors=faces, edgecolors="k", linewidths=0.4, alpha=0.85))
    lb, ub = sol.problem.theta_lb, sol.problem.theta_ub
    ax.set_xlim(lb[i] * sx, ub[i] * sx)
    ax.set_ylim(lb[j] * sy, ub[j] * sy)
    if contour is not None:
        _contour(ax, sol, (i, j), fixed, contour, scale)
    ax.set_xlabel(names[0] if names else f"theta[{i}]")
    ax.set_ylabel(names[1] if names else f"theta[{j}]")
    ax.set_title(title or f"{len(polys)} regions in the slice", fontsize=10)
    return ax


def _contour(ax, sol, dims, fixed, entry: int, scale, n: int = 120) -> None:
    i, j = dims
    lb, ub = sol.problem.theta_lb, sol.problem.theta_ub
    xs, ys = np.linspace(lb[i], ub[i], n), np.linspace(lb[j], ub[j], n)
    grid = np.full((n, n), np.nan)
    theta = fixed.copy()
    for a, y in enumerate(ys):
        for c, x in enumerate(xs):
            theta[i], theta[j] = x, y
            r = sol.locate(theta)
            if r >= 0:
                grid[a, c] = sol.F[r, entry] @ theta + sol.g[r, entry]
    cs = ax.contour(xs * scale[0], ys * scale[1], grid, levels=10, colors="k", linewidths=0.6)
    ax.clabel(cs, fontsize=7)
