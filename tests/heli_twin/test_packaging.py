"""A wheel built from the repository runs every subcommand from any folder, as a new user runs it."""

import filecmp
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """The wheel, installed (not editable) into a temporary target folder."""
    wheels = tmp_path_factory.mktemp("wheel")
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                            "--disable-pip-version-check", "-w", str(wheels), str(ROOT)],
                           capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stderr[-3000:]
    assert "Deprecat" not in build.stdout + build.stderr  # no setuptools deprecation warnings
    (wheel,) = wheels.glob("heli_twin-*.whl")
    target = tmp_path_factory.mktemp("site")
    inst = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-compile",
                           "--disable-pip-version-check", "--target", str(target), str(wheel)],
                          capture_output=True, text=True, timeout=600)
    assert inst.returncode == 0, inst.stderr[-3000:]
    _share_compiled_kernels(target, tmp_path_factory.mktemp("warm"))
    return wheel, target


def _share_compiled_kernels(target: Path, scratch: Path) -> None:
    """The checkout's compiled numba kernels, made valid for the installed copy: the installed
    sources get their checkout twins' modification times (numba keys a cache to its source's
    time and size) and the checkout's cache files beside them.  A fresh install compiles them
    all on its first run (130-180 s on 2 cores, the suite's longest test, and a second compile of
    what the checkout's own tests compile too); what is tested here is the installed package,
    not numba's compiler.  The checkout runs the same command first, so that its cache holds
    every kernel the installed runs call; a source that differs keeps its own (and compiles)."""
    warm = _run(ROOT, scratch, scratch / "cache", "-m", "heli_twin.run", "regulation", "--plant", "twin",
                "--duration", "3", "--no-video", "--out", str(scratch / "out"))
    assert warm.returncode == 0, warm.stderr[-2000:]
    for src in target.rglob("*.py"):
        mine = ROOT / src.relative_to(target)
        if not mine.is_file() or not filecmp.cmp(src, mine, shallow=False):
            continue
        built = sorted((mine.parent / "__pycache__").glob(f"{mine.stem}.*.nb[ic]"))
        if not built:
            continue
        stat = mine.stat()
        os.utime(src, ns=(stat.st_atime_ns, stat.st_mtime_ns))
        (src.parent / "__pycache__").mkdir(exist_ok=True)
        for f in built:
            shutil.copy2(f, src.parent / "__pycache__" / f.name)


def _run(target: Path, cwd: Path, cache: Path, *argv: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "MUJOCO_GL")}
    env.update(PYTHONPATH=str(target), HELI_TWIN_CACHE=str(cache))
    return subprocess.run([sys.executable, *argv], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=600)


def test_wheel_carries_the_models(installed):
    wheel, _ = installed
    names = zipfile.ZipFile(wheel).namelist()
    assert "heli_twin/_models/heli3dof/scene.xml" in names
    assert "heli_twin/_models/heli3dof/heli3dof.xml" in names
    assert not any(n.startswith(("tests/", "benchmarks/")) for n in names)
    # every package of the source tree is in the wheel (a subpackage left out of pyproject's list
    # would only fail on a user's machine)
    for pkg in ("heli_twin", "controllers"):
        for init in sorted((ROOT / pkg).rglob("__init__.py")):
            assert init.relative_to(ROOT).as_posix() in names, init


def test_installed_package_runs_from_another_folder(installed, tmp_path):
    _, target = installed
    cwd, cache = tmp_path / "elsewhere", tmp_path / "cache"
    cwd.mkdir()
    where = _run(target, cwd, cache, "-c", "import heli_twin, heli_twin.model as m; "
                                            "print(heli_twin.__file__); print(m.MODEL_DIR)")
    assert where.returncode == 0, where.stderr[-2000:]
    pkg, models = where.stdout.split()
    assert Path(pkg).is_relative_to(target) and Path(models).is_relative_to(target)
    fid = _run(target, cwd, cache, "-m", "heli_twin.run", "fidelity")
    assert fid.returncode == 0, fid.stderr[-2000:]
    assert "18 of 18 checks pass" in fid.stdout
    # regulation: its law (55 regions) is solved and its tree built in the empty cache in seconds
    exp = _run(target, cwd, cache, "-m", "heli_twin.run", "regulation", "--plant", "twin", "--duration", "3",
               "--no-video", "--out", str(tmp_path / "out"))
    assert exp.returncode == 0, exp.stderr[-2000:]
    assert (tmp_path / "out" / "regulation_empc.png").stat().st_size > 10_000
    # the law and its tree went to the cache folder, not into the installed package
    cached = sorted(p.name for p in cache.iterdir() if p.suffix == ".npz")
    assert any(n.endswith(".tree.npz") for n in cached) and len(cached) == 2, cached
    # beside them only their build locks (controllers.build_lock), which hold nothing
    locks = [p for p in cache.iterdir() if p.suffix != ".npz"]
    assert sorted(p.name for p in locks) == [n + ".lock" for n in cached], locks
    assert all(p.stat().st_size == 0 for p in locks)
    assert not list(target.rglob("*.npz"))
    print(fid.stdout)
