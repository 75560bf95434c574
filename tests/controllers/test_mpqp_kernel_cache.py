"""numba's cache of the solver's kernels is dropped when a compiled module changes (numba itself
checks only each function's own file, so a caller kept the machine code of an edited callee)."""

from pathlib import Path

import numba

import controllers.mpqp as mpqp
from controllers.mpqp import kernel_cache


def _package(tmp_path: Path) -> Path:
    (tmp_path / "caller.py").write_text("@njit(cache=True)\ndef f(x):\n    return g(x)\n")
    (tmp_path / "callee.py").write_text("@njit(cache=True)\ndef g(x):\n    return x + 1\n")
    (tmp_path / "plain.py").write_text("def h():\n    return 2\n")
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    for name in ("caller.f-1.py311.nbi", "caller.f-1.py311.1.nbc", "callee.g-1.py311.nbi"):
        (cache / name).write_bytes(b"cached")
    (cache / "plain.cpython-311.pyc").write_bytes(b"bytecode")
    return cache


def test_an_edited_callee_drops_every_cached_kernel_and_nothing_else(tmp_path):
    cache = _package(tmp_path)
    assert kernel_cache.refresh(tmp_path)  # never stamped: caches of unknown sources go
    assert sorted(p.name for p in cache.iterdir()) == ["kernels.sha256", "plain.cpython-311.pyc"]
    (cache / "caller.f-1.py311.nbi").write_bytes(b"cached again")
    assert not kernel_cache.refresh(tmp_path)  # the same sources: kept
    assert (cache / "caller.f-1.py311.nbi").exists()
    (tmp_path / "plain.py").write_text("def h():\n    return 3\n")  # no compiled function in it
    assert not kernel_cache.refresh(tmp_path)
    (tmp_path / "callee.py").write_text("@njit(cache=True)\ndef g(x):\n    return x + 2\n")
    assert kernel_cache.refresh(tmp_path)
    assert not (cache / "caller.f-1.py311.nbi").exists()
    assert (cache / kernel_cache.STAMP).read_text() == kernel_cache.stamp(tmp_path)


def _numba_cache(folder: Path) -> Path:
    """Where numba caches the solver's kernels, by numba's own settings: ``__pycache__`` beside
    the sources, or a folder of NUMBA_CACHE_DIR (which ``make test-portable`` sets)."""
    from controllers.mpqp import region_kernel

    found = kernel_cache.cache_folder(region_kernel.build, folder)
    if numba.config.CACHE_DIR:
        assert Path(numba.config.CACHE_DIR).resolve() in found.resolve().parents
    else:
        assert found == folder / "__pycache__"
    return found


def test_the_solver_package_is_stamped_with_its_own_compiled_sources():
    folder = Path(mpqp.__file__).parent
    stamp = (_numba_cache(folder) / kernel_cache.STAMP).read_text()
    assert stamp == kernel_cache.stamp(folder)
    compiled = {p.name for p in folder.glob("*.py") if kernel_cache.MARK in p.read_text()}
    assert {"region_kernel.py", "expand_kernel.py", "certificate_kernel.py", "dense_lp.py"} <= compiled


def test_the_stamp_goes_where_numba_puts_the_cache(tmp_path):
    _numba_cache(Path(mpqp.__file__).parent)
    assert kernel_cache.cache_folder(object(), tmp_path) == tmp_path / "__pycache__"  # not numba's
    elsewhere = tmp_path / "numba-cache" / "mpqp"
    _package(tmp_path)
    assert not kernel_cache.refresh(tmp_path, elsewhere)  # nothing cached there yet: it is only stamped
    assert (elsewhere / kernel_cache.STAMP).read_text() == kernel_cache.stamp(tmp_path)
