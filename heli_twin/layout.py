"""The layout of the code as documentation, read from the source (no module is imported):
``python -m heli_twin.layout`` writes the README's one-screen layout and the module table of
``docs/architecture.md``; a test checks both are current and list every module."""

from __future__ import annotations

import argparse
import ast
import sys
from pathlib import Path

from heli_twin import docblocks

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("controllers", "heli_twin")
#: what each folder is for (one line each in the README)
FOLDERS = {
    "controllers": "control laws and their design; knows nothing of MuJoCo or helicopters",
    "controllers/mpqp": "the mpQP solver: region walk, certificate, search tree, solution files",
    "controllers/codegen": "the explicit law as C (tree, leaves, laws) and its checks",
    "heli_twin": "the twin, its parameters, experiments, plots, videos and the CLI",
    "heli_twin/campaigns": "what-if campaigns on Dask (sampled rigs, design grids)",
    "heli_twin/identify": "the twin made the user's rig: excitation, logs, the fit (rig.json)",
}


def modules(root: Path = ROOT) -> list[tuple[str, str]]:
    """(module path relative to ``root``, the first line of its docstring) of every module."""
    out = []
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            if "__pycache__" in path.parts or path.parent.name == "_models":
                continue
            doc = (ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"))) or "").strip()
            out.append((path.relative_to(root).as_posix(), doc.splitlines()[0] if doc else ""))
    return out


def summary(root: Path = ROOT) -> str:
    """The README's layout: one line per folder with its modules' names."""
    by_folder: dict[str, list[str]] = {}
    for rel, _ in modules(root):
        folder, name = rel.rsplit("/", 1)
        by_folder.setdefault(folder, []).append(name[:-3])
    lines = ["```"]
    for folder, names in by_folder.items():
        lines.append(f"{folder + '/':<22}{FOLDERS.get(folder, '')}")
        lines.extend(_wrap(" ".join(n for n in names if n != "__init__"), 96, " " * 4))
    lines.append("```")
    return "\n".join(lines)


def table(root: Path = ROOT) -> str:
    """docs/architecture.md's table: every module with the first line of its docstring."""
    rows = ["| module | what it is |", "|---|---|"]
    rows += [f"| `{rel}` | {doc.replace('|', '/')} |" for rel, doc in modules(root)]
    return "\n".join(rows)


def _wrap(text: str, width: int, indent: str) -> list[str]:
    lines, line = [], ""
    for word in text.split():
        if line and len(indent) + len(line) + 1 + len(word) > width:
            lines.append(indent + line)
            line = word
        else:
            line = f"{line} {word}".strip()
    return lines + ([indent + line] if line else [])


def main(argv: list[str] | None = None) -> int:
    """The command line: print the layout, or write both generated blocks."""
    ap = argparse.ArgumentParser(prog="python -m heli_twin.layout", description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="update README.md and docs/architecture.md")
    args = ap.parse_args(argv)
    if args.write:
        docblocks.write(ROOT / "README.md", "layout", summary())
        docblocks.write(ROOT / "docs" / "architecture.md", "modules", table())
    else:
        print(summary())
    return 0


if __name__ == "__main__":
    sys.exit(main())
