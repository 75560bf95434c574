"""The project's exception hierarchy.

Every error raised on purpose by ``controllers`` or ``heli_twin`` derives from
:class:`ControlError` (a neutral name: this package knows nothing of helicopters;
``heli_twin.HeliTwinError`` is the same class).  Each subclass also derives from the built-in exception a
caller would naturally catch (``ValueError``, ``TypeError``, ``OSError``,
``RuntimeError``), so ``except ValueError`` keeps working.  Messages say what was
wrong and how to fix it.

This module imports nothing, so every subpackage (``controllers.mpqp``
included) may use it without learning anything about helicopters.
"""

from __future__ import annotations


class ControlError(Exception):
    """Base class of every error the project raises on purpose (``heli_twin.HeliTwinError`` is
    the same class under the project's name)."""


class InvalidInputError(ControlError, ValueError):
    """An argument has the wrong value, shape or type (NaN, a negative mass, ...)."""


class ShapeError(InvalidInputError):
    """A matrix or vector has the wrong shape."""


class UnknownNameError(InvalidInputError, KeyError):
    """A name (profile, scenario, controller, backend) is not one of the valid ones."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class DataError(InvalidInputError):
    """A recorded data file (a log) cannot be used: a missing channel, non-increasing time, NaN rows,
    the wrong sample rate or units, too short or too quiet for what it is asked to show."""


class InfeasibleProblemError(ControlError, ValueError):
    """An optimization problem has no feasible point at all."""


class SolverError(ControlError, RuntimeError):
    """A numerical solver failed in a way the caller cannot fix by changing input."""


class RegionLimitError(SolverError):
    """An mpQP partition has more regions than the caller allowed (``max_regions``)."""


class SolveLimitError(RegionLimitError):
    """An mpQP solve ran past the caller's time limit (``time_limit_s``)."""


class IncompleteSolutionError(SolverError):
    """An mpQP solve ended with facets its coverage certificate could not settle (``strict=True``):
    the partition may miss regions there."""


class IncompleteSolutionWarning(UserWarning):
    """An mpQP solve ended with facets its coverage certificate could not settle; the solution's
    ``info`` lists how many and where (``strict=True`` raises IncompleteSolutionError instead)."""


class CampaignError(ControlError, RuntimeError):
    """A campaign cannot start or go on: no scheduler at the address, an unusable output folder."""


class ArtifactError(ControlError, OSError):
    """A saved artifact is missing, corrupted, of another schema, or of another problem."""


class CompilerError(ControlError, RuntimeError):
    """No C compiler was found, or generated C code did not compile or run."""


class RenderError(ControlError, RuntimeError):
    """Offscreen rendering is unavailable or failed (missing OpenGL library, ...)."""


class BrowserError(ControlError, RuntimeError):
    """A page cannot be checked in a browser: Chromium, ChromeDriver or selenium is missing."""


def unknown_name(kind: str, name: object, valid) -> UnknownNameError:
    """Build the error for an unknown ``name`` of ``kind``, listing the valid ones."""
    choices = ", ".join(sorted(str(v) for v in valid))
    return UnknownNameError(f"unknown {kind} {name!r}; valid {kind}s are: {choices}")


class RankDeficientError(InvalidInputError):
    """Equality constraints of an mpQP are linearly dependent (or fix every decision variable)."""


class NotStrictlyConvexError(InvalidInputError):
    """An mpQP's Hessian is not positive definite on the null space of its equalities, so its
    optimizer is not unique (mpLPs among them): out of scope for the mpQP solver."""


class EmptyParameterSetError(InfeasibleProblemError):
    """An mpQP's parameter set (box and polytope) has no interior point."""


class UnboundedParameterSetError(InvalidInputError):
    """An mpQP's parameter set is unbounded (no box, and the polytope leaves a direction open)."""
