"""The controller contract of a closed loop: what every controller offers, and the optional
capabilities a loop uses when a controller has them (checked with ``isinstance``; every
controller of the project declares its optional attributes, None where it has none).

Units: measurements and outputs in the paper's order, rad, rad/s and V; periods in s.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Controller(Protocol):
    """``u = controller(y, t)`` every ``period_s`` seconds (None: the loop is told the period);
    ``reset()`` before a run."""

    period_s: float | None

    def __call__(self, y, t: float = 0.0) -> Sequence[float]: ...
    def reset(self) -> None: ...


@runtime_checkable
class Observing(Protocol):
    """A controller with an observer: fed every sample's measurement, or a held stretch at once
    (``ys`` one sample's angles per row)."""

    def observe(self, y) -> None: ...
    def observe_many(self, ys: np.ndarray) -> None: ...


@runtime_checkable
class InputMap(Protocol):
    """A static map of the held output, applied at every sample: ``input_map(u, y)`` -> u'."""

    def __call__(self, u, y) -> Sequence[float]: ...


@runtime_checkable
class HeldInputMap(InputMap, Protocol):
    """An input map with a fast path for one held ``u``: ``held(u)`` -> ``y -> u'``."""

    def held(self, u) -> Callable[[np.ndarray], Sequence[float]]: ...


@runtime_checkable
class Equipped(Protocol):
    """What a controller may carry for the rig it was designed on: ``v_op``, the quiescent voltage
    [V] of its design model that the loop adds to its output (None: the plant's own), and an
    ``input_map`` (None: none)."""

    v_op: float | None
    input_map: InputMap | None


@runtime_checkable
class CountsOutside(Protocol):
    """An explicit law that counts the calls outside its partition (answered by the nearest
    region's law)."""

    outside_count: int


def v_op_of(controller) -> float | None:
    """The controller's design-model quiescent voltage [V], None where it states none."""
    return controller.v_op if isinstance(controller, Equipped) else None


def input_map_of(controller) -> InputMap | None:
    """The controller's input map, None where it has none."""
    return controller.input_map if isinstance(controller, Equipped) else None


def outside_count_of(controller) -> int:
    """How many calls fell outside the controller's partition (0 for a controller without one)."""
    return int(controller.outside_count) if isinstance(controller, CountsOutside) else 0
