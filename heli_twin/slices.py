"""Partition slices of the helicopter's explicit laws, with the parameters named and in degrees.

The parameters of the regulation law are the state; the tracking law's are
[state, u(k-1), y_ref].  Names at the edge: ``eps``, ``p``, ``lambda`` (deg), ``eps_dot``,
``p_dot``, ``lambda_dot`` (deg/s), ``u_f_prev``, ``u_b_prev`` (V), ``eps_ref``, ``p_ref``,
``lambda_ref`` (deg); inside, radians.
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np

from controllers.errors import InvalidInputError, unknown_name

STATE = (("eps", "deg"), ("p", "deg"), ("lambda", "deg"), ("eps_dot", "deg/s"), ("p_dot", "deg/s"),
         ("lambda_dot", "deg/s"))
TRACKING = STATE + (("u_f_prev", "V"), ("u_b_prev", "V"), ("eps_ref", "deg"), ("p_ref", "deg"),
                    ("lambda_ref", "deg"))


def parameters(tracking: bool) -> tuple[tuple[str, str], ...]:
    """(name, unit at the edge) of each parameter of the regulation or tracking law."""
    return TRACKING if tracking else STATE


def to_internal(unit: str) -> float:
    """Factor from the edge unit to the internal one (deg -> rad; V stays V)."""
    return math.pi / 180.0 if unit.startswith("deg") else 1.0


def parse_slice(tracking: bool, dims: str, at: list[str] | None):
    """(indices of the two named parameters, {index: internal value}) from the CLI's words."""
    params = parameters(tracking)
    names = [n for n, _ in params]
    words = [w.strip() for w in str(dims).split(",")]
    if len(words) != 2 or words[0] == words[1]:
        raise InvalidInputError(f"--dims takes two different parameter names, e.g. eps,lambda; got {dims!r}")
    for w in words:
        if w not in names:
            raise unknown_name("parameter", w, names)
    fixed = {}
    for item in at or []:
        name, sep, value = item.partition("=")
        if not sep:
            raise InvalidInputError(f"--at takes NAME=VALUE (e.g. eps_dot=5), got {item!r}")
        if name not in names:
            raise unknown_name("parameter", name, names)
        try:
            v = float(value)
        except ValueError:
            raise InvalidInputError(f"--at {name}= needs a number, got {value!r}") from None
        if not math.isfinite(v):
            raise InvalidInputError(f"--at {name}= needs a finite number, got {value!r}")
        k = names.index(name)
        fixed[k] = v * to_internal(params[k][1])
    return (names.index(words[0]), names.index(words[1])), fixed


def plot(controller, dims: tuple[int, int], fixed: dict[int, float], path: str | Path, title: str = ""):
    """Draw and save the slice of ``controller``'s (an ExplicitMPC) partition; returns (path, the
    slice's theta)."""
    from heli_twin.plots import save

    sol = controller.solution
    params = parameters(controller.tracking)
    lb, ub = sol.problem.theta_lb, sol.problem.theta_ub
    theta = 0.5 * (lb + ub)
    for k, v in fixed.items():
        if not lb[k] - 1e-12 <= v <= ub[k] + 1e-12:
            unit = params[k][1]
            f = to_internal(unit)
            raise InvalidInputError(f"--at {params[k][0]}={v / f:g} {unit} is outside the law's box "
                                    f"[{lb[k] / f:g}, {ub[k] / f:g}] {unit}")
        theta[k] = v
    (i, j) = dims
    names = tuple(f"{params[d][0]} [{params[d][1]}]" for d in dims)
    scale = tuple(1.0 / to_internal(params[d][1]) for d in dims)
    at = textwrap.fill(", ".join(f"{params[k][0]}={theta[k] * (1 / to_internal(params[k][1])):g}"
                   for k in range(len(params)) if k not in dims), 72)
    ax = sol.plot_slice((i, j), theta, m=controller.m, contour=0, names=names, scale=scale)
    ax.set_title(f"{title}: {ax.get_title()}\n({at})", fontsize=10)  # "N regions in the slice"
    ax.figure.tight_layout()
    return save(ax.figure, path), np.asarray(theta)
