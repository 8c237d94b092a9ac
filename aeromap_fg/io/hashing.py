"""Content hashes of files, directories and JSON objects, so results can be traced and cached."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

_CHUNK = 1 << 20


def sha256_file(path: str | Path) -> str:
    """SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with Path(path).open("rb") as fh:
        for block in iter(lambda: fh.read(_CHUNK), b""):
            digest.update(block)
    return digest.hexdigest()


#: digests of directories already hashed in this process, by (path, files' names, sizes, mtimes):
#: a sweep names the same site and flight in many jobs, and a site is hundreds of MB
_TREE_CACHE: dict[tuple, str] = {}


def sha256_tree(path: str | Path) -> str:
    """SHA-256 over every file below a directory (relative names and contents), order-independent."""
    root = Path(path)
    files = sorted(p for p in root.rglob("*") if p.is_file())
    signature = (str(root.resolve()), tuple((str(f.relative_to(root)), f.stat().st_size, f.stat().st_mtime_ns) for f in files))
    cached = _TREE_CACHE.get(signature)
    if cached is not None:
        return cached
    digest = hashlib.sha256()
    for file in files:
        digest.update(str(file.relative_to(root)).encode())
        digest.update(sha256_file(file).encode())
    _TREE_CACHE[signature] = digest.hexdigest()
    return _TREE_CACHE[signature]


def sha256_path(path: str | Path) -> str:
    """Hash of a file or of a whole directory."""
    path = Path(path)
    return sha256_tree(path) if path.is_dir() else sha256_file(path)


def canonical_json(obj: Any) -> str:
    """JSON with sorted keys and no whitespace: the same object always gives the same text."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)


def sha256_json(obj: Any) -> str:
    """Hash of a JSON-serialisable object (configuration, job parameters)."""
    return hashlib.sha256(canonical_json(obj).encode()).hexdigest()
