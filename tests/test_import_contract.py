"""The layering rules, checked on every module's imports (module level and inside functions):

1. ``controllers`` never imports ``heli_twin`` (nor MuJoCo: it knows nothing of the twin);
2. ``controllers.mpqp`` imports nothing of the project but itself, ``controllers.errors``,
   ``controllers.artifact`` and ``controllers.tolerances`` (it knows nothing of helicopters or MPC);
3. ``controllers.codegen`` imports only ``controllers`` (the law it writes, not the rig);
4. code outside ``controllers.mpqp`` uses its public face (``from controllers.mpqp import ...``),
   never its modules (the tests may reach inside);
5. no import cycle among the solver's modules, lazy imports inside functions included."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _imports(path: Path) -> set[str]:
    """The absolute module names ``path`` imports (relative imports resolved)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = ".".join(path.relative_to(ROOT).with_suffix("").parts[:-1])
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module
            folder = ROOT.joinpath(*module.split("."))
            subs = {f"{module}.{a.name}" for a in node.names if (folder / f"{a.name}.py").is_file()}
            # "from package import module" imports the module; anything else, the package's names
            names |= subs if len(subs) == len(node.names) else subs | {module}
    return names


def _modules(package: str) -> list[Path]:
    return sorted(p for p in (ROOT / package).rglob("*.py") if "__pycache__" not in p.parts)


def _under(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


@pytest.mark.parametrize("path", _modules("controllers"), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_controllers_import_no_twin(path):
    bad = {n for n in _imports(path) if _under(n, "heli_twin") or _under(n, "mujoco")}
    assert not bad, f"{path.relative_to(ROOT)} imports {sorted(bad)}"


@pytest.mark.parametrize("path", _modules("controllers/mpqp"), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_the_solver_imports_only_itself_and_the_errors(path):
    project = {n for n in _imports(path) if _under(n, "controllers") or _under(n, "heli_twin")}
    allowed = ("controllers.errors", "controllers.artifact", "controllers.tolerances")
    bad = {n for n in project if not (_under(n, "controllers.mpqp") or n in allowed)}
    assert not bad, f"{path.relative_to(ROOT)} imports {sorted(bad)}"


@pytest.mark.parametrize("path", _modules("controllers/codegen"), ids=lambda p: str(p.relative_to(ROOT)))
def test_codegen_imports_only_controllers(path):
    bad = {n for n in _imports(path) if _under(n, "heli_twin") or _under(n, "mujoco")}
    assert not bad, f"{path.relative_to(ROOT)} imports {sorted(bad)}"


OUTSIDE = [p for pkg in ("heli_twin", "controllers", "benchmarks", "scripts") for p in _modules(pkg)
           if "mpqp" not in p.relative_to(ROOT).parts]


@pytest.mark.parametrize("path", OUTSIDE, ids=lambda p: str(p.relative_to(ROOT)))
def test_outside_code_uses_the_solvers_public_face(path):
    bad = {n for n in _imports(path) if n.startswith("controllers.mpqp.")}
    assert not bad, f"{path.relative_to(ROOT)} imports {sorted(bad)}; import the names from controllers.mpqp"


def test_the_solver_has_no_import_cycle():
    graph = {}
    for path in _modules("controllers/mpqp"):
        name = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        if name.endswith(".__init__"):
            continue
        graph[name] = {n for n in _imports(path) if n.startswith("controllers.mpqp.") and n != name}
    state: dict[str, int] = {}

    def visit(node, trail):
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                raise AssertionError("import cycle: " + " -> ".join(trail[trail.index(nxt):] + [nxt]))
            if nxt not in state:
                visit(nxt, trail + [nxt])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    assert len(graph) > 20


def test_the_checker_sees_a_violation(tmp_path, monkeypatch):
    """The rules can fail: in a tree of our shape, a solver module that imports the twin (by an
    absolute import inside a function) and MPC code (by a relative import) is caught."""
    probe = tmp_path / "controllers" / "mpqp" / "probe.py"
    probe.parent.mkdir(parents=True)
    probe.write_text("def f():\n    from heli_twin import params\n\nfrom ..mpc import MPCSpec\n"
                     "from . import lp\n")
    monkeypatch.setattr(__import__(__name__, fromlist=["ROOT"]), "ROOT", tmp_path)
    assert _imports(probe) == {"heli_twin", "controllers.mpc", "controllers.mpqp"}
    with pytest.raises(AssertionError, match="heli_twin"):
        test_controllers_import_no_twin(probe)
    with pytest.raises(AssertionError, match="controllers.mpc"):
        test_the_solver_imports_only_itself_and_the_errors(probe)
