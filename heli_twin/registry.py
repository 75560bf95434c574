"""One small registry class for every concept the command line and the tests enumerate.

Scenarios (``heli_twin.scenarios``), controllers (``heli_twin.baselines``), plants
(``heli_twin.plants``) and OpenGL backends (``heli_twin.gl``) each own one
:class:`Registry`.  Argparse choices, ``all``, the tests that sweep every combination
and the README tables are derived from them, so a new entry is added in one place.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Generic, TypeVar

from controllers.errors import InvalidInputError, unknown_name

T = TypeVar("T")


class Registry(Generic[T]):
    """Named entries of one ``kind``, in the order they were added."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._entries: dict[str, T] = {}

    def add(self, name: str, entry: T) -> T:
        """Register ``entry`` under ``name`` (a name may be registered once)."""
        if not isinstance(name, str) or not name.isidentifier():
            raise InvalidInputError(f"a {self.kind} name must be an identifier, got {name!r}")
        if name in self._entries:
            raise InvalidInputError(f"{self.kind} {name!r} is already registered")
        self._entries[name] = entry
        return entry

    def register(self, name: str) -> Callable[[T], T]:
        """Decorator form of :meth:`add`."""
        return lambda entry: self.add(name, entry)

    def get(self, name: str) -> T:
        try:
            return self._entries[name]
        except (KeyError, TypeError):
            raise unknown_name(self.kind, name, self._entries) from None

    def names(self) -> tuple[str, ...]:
        return tuple(self._entries)

    def items(self):
        return self._entries.items()

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)

    def __len__(self) -> int:
        return len(self._entries)

    def __getitem__(self, name: str) -> T:
        return self.get(name)
