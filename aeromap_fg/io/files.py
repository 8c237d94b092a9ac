"""Opening input files so that every operating-system failure is one line naming the file.

A binary file given where text is expected, a directory where a file is expected, a file
without read permission: each raises :class:`~aeromap_fg.errors.InputError` with the
path and the reason, never ``UnicodeDecodeError`` or a bare ``OSError``.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path
from typing import Any

from aeromap_fg.errors import InputError


def os_reason(exc: OSError) -> str:
    """The human part of an OSError ("Permission denied", "No space left on device")."""
    return exc.strerror or type(exc).__name__


def read_text(path: str | Path, what: str = "file") -> str:
    """The whole file as UTF-8 text; InputError naming ``path`` when it is missing, unreadable or binary."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            data = fh.read(8192)
            # a NUL byte never appears in the package's text formats: an image, an archive, a
            # GeoTIFF; decided on the first 8 KiB, so a multi-GB raster given as --gt is not read
            if b"\0" in data:
                raise InputError(f"{path}: is a binary file, not a text {what}")
            data += fh.read()
    except FileNotFoundError:
        raise InputError(f"{what} not found: {path}") from None
    except IsADirectoryError:
        raise InputError(f"{what} {path} is a directory, not a file") from None
    except OSError as exc:
        raise InputError(f"cannot read {what} {path}: {os_reason(exc)}") from None
    try:
        return data.decode("utf-8-sig")  # a BOM (spreadsheet exports) is not part of the header
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise InputError(f"{path}:{line}: not UTF-8 text (a binary file given as {what}?)") from None


def require_text_file(path: str | Path, what: str = "file") -> Path:
    """Check that ``path`` is a readable text file before a third-party reader (evo) opens it."""
    read_text(path, what)
    return Path(path)


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` (parents created); an OS failure is an InputError naming the file."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    except OSError as exc:
        raise InputError(f"cannot write {path}: {os_reason(exc)}") from None
    return path


def copy_file(src: str | Path, dst: str | Path, what: str = "file") -> Path:
    """Copy the bytes of ``src`` to ``dst`` (``shutil.copyfile``); an OS failure is an
    InputError naming the file (as ``write_text``): ``src`` missing, ``dst`` not writable."""
    try:
        shutil.copyfile(src, dst)
    except FileNotFoundError as exc:
        if not Path(src).exists():
            raise InputError(f"{what} not found: {src}") from None
        raise InputError(f"cannot write {dst}: {os_reason(exc)}") from None
    except OSError as exc:
        raise InputError(f"cannot copy {what} {src} to {dst}: {os_reason(exc)}") from None
    return Path(dst)


def write_json(path: str | Path, obj: Any, *, indent: int = 1, **dumps_options: Any) -> Path:
    """Write ``obj`` as JSON to ``path`` (parents created; ``dumps_options`` go to ``json.dumps``)."""
    return write_text(path, json.dumps(obj, indent=indent, **dumps_options))


def safe_name(name: str) -> str:
    """A flight or method name as one folder name (``evaluate``'s ``flights/<name>/``): runs of
    other characters become ``_``; case and ``.``, ``-``, ``_`` are kept."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("_") or "flight"


def slug(label: str) -> str:
    """A job label part as a lower-case folder name (the sweeps' ``runs/<flight>/<config>/...``)."""
    return re.sub(r"[^A-Za-z0-9.]+", "-", label).strip("-").lower()
