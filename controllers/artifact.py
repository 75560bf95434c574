"""Saved artifacts: ``np.savez_compressed`` archives with a verified JSON manifest.

Every archive holds its arrays and one ``manifest`` entry (JSON): a schema name, the
SHA-256 of every array (name, dtype, shape and bytes), and whatever the caller adds.
:func:`write` is atomic: the archive is written to a temporary file in the target's
folder and then moved over the target, so two processes writing the same artifact at
once never leave a torn file.  :func:`read` refuses an unreadable file, another schema
and any array whose checksum does not match.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import tempfile
import zipfile
from importlib import metadata
from pathlib import Path

import numpy as np

from controllers.errors import ArtifactError


def array_digest(arrays: dict[str, np.ndarray]) -> str:
    """SHA-256 over the arrays' names, dtypes, shapes and bytes (sorted by name)."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(name.encode())
        h.update(str(a.dtype).encode())
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def versions(*packages: str) -> dict[str, str]:
    """Python's and the named packages' versions, for a manifest."""
    out = {"python": platform.python_version()}
    for pkg in packages:
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "unknown"
    return out


def write(path: str | Path, schema: str, arrays: dict[str, np.ndarray], what: str, **manifest) -> Path:
    """Write ``arrays`` and a manifest (schema, array checksums, ``manifest``) atomically."""
    path = Path(path)
    arrays = {k: np.ascontiguousarray(v) for k, v in arrays.items()}
    if "manifest" in arrays:
        raise ArtifactError("an artifact array may not be called 'manifest'")
    head = {"schema": schema, "arrays_sha256": array_digest(arrays), **manifest}
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, "wb") as fh:
            np.savez_compressed(fh, manifest=np.array(json.dumps(head)), **arrays)  # type: ignore[arg-type]
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
        tmp = None
    except OSError as exc:
        raise ArtifactError(f"cannot write the {what} to {path}: {exc.strerror or exc}") from None
    finally:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)
    return path


def read(path: str | Path, schema: str, what: str, names: tuple[str, ...] | None = None
         ) -> tuple[dict, dict[str, np.ndarray]]:
    """(manifest, arrays) of the artifact at ``path``, verified; ``names`` the arrays expected
    (default: every array in the file)."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            manifest = json.loads(str(z["manifest"]))
            keys = names if names is not None else tuple(k for k in z.files if k != "manifest")
            arrays = {k: z[k] for k in keys}
    except FileNotFoundError:
        raise ArtifactError(f"no {what} at {path}") from None
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, json.JSONDecodeError, EOFError) as exc:
        raise ArtifactError(f"{path} is not a readable {what} ({exc}); delete it and make it again") from None
    if not isinstance(manifest, dict) or manifest.get("schema") != schema:
        found = manifest.get("schema") if isinstance(manifest, dict) else None
        raise ArtifactError(f"{path} has schema {found!r}, this version reads {schema!r}; "
                            f"make the {what} again")
    if array_digest(arrays) != manifest.get("arrays_sha256"):
        raise ArtifactError(f"{path} is corrupted (array checksum mismatch); delete it and make it again")
    return manifest, arrays
