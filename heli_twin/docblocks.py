"""Generated blocks of the Markdown documents: text between ``<!-- NAME:begin -->`` and
``<!-- NAME:end -->`` that a command writes (the claims table, the registries, the layout, the
benchmark figures) and a test compares with what the code gives now, so none can drift."""

from __future__ import annotations

import re
from pathlib import Path

from controllers.errors import InvalidInputError


def _pattern(name: str) -> re.Pattern:
    return re.compile(rf"<!-- {re.escape(name)}:begin -->\n(.*?)<!-- {re.escape(name)}:end -->", re.S)


def read(path: Path | str, name: str) -> str:
    """The text of block ``name`` in the file at ``path`` (without its markers)."""
    path = Path(path)
    found = _pattern(name).search(path.read_text(encoding="utf-8"))
    if found is None:
        raise InvalidInputError(f"{path} has no <!-- {name}:begin --> ... <!-- {name}:end --> block; "
                                "add the two markers where the generated text belongs")
    return found.group(1).rstrip("\n")


def write(path: Path | str, name: str, text: str) -> None:
    """Replace block ``name`` in the file at ``path`` with ``text``."""
    path = Path(path)
    read(path, name)  # the clear error when the markers are missing
    block = f"<!-- {name}:begin -->\n{text.rstrip()}\n<!-- {name}:end -->"
    path.write_text(_pattern(name).sub(lambda _: block, path.read_text(encoding="utf-8")), encoding="utf-8")
