"""Atomic, exclusive, fresh output directories (``site build``, ``fuse``, ``run``, ``evaluate``).

An output directory is written into a temporary sibling (``.NAME.tmp-XXXX`` beside the
target) and renamed into place when everything is written, so a crash, a full disk or
Ctrl-C leaves the previous content untouched and never a torn or mixed directory. A lock
file beside the target (``.NAME.lock``, ``flock``: released by the kernel when the writer
dies, so a SIGKILL leaves no stale lock) makes a second concurrent writer fail at once.
An existing non-empty target is refused unless ``force`` (the commands' ``--force``): it is
then replaced as a whole, never merged, so no file of a previous run survives.

A sibling, not ``/tmp``: ``rename`` is atomic only within one file system, and paths
relative to the target (``run.json`` records ``../../gt.tum``) mean the same from it.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import shutil
import tempfile
from pathlib import Path
from typing import Iterator

from aeromap_fg.errors import InputError
from aeromap_fg.io.files import os_reason


def _describe(exc: OSError, path: Path) -> str:
    return f"cannot write {path}: {os_reason(exc)}"  # e.g. "No space left on device"


def check_output_dir(target: str | Path, *, force: bool = False, what: str = "output directory") -> Path:
    """Refuse early (before hours of work) an output directory that cannot be made fresh.

    InputError when ``target`` is a file, a non-empty directory without ``force``, or when
    its parent cannot be created or written.
    """
    target = Path(target)
    if target.exists() or target.is_symlink():
        if not target.is_dir():
            raise InputError(f"{what} {target} exists and is not a directory")
        if not force and any(target.iterdir()):
            raise InputError(f"{what} {target} exists and is not empty (use --force to replace it)")
    parent = target.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):  # mkdir met a file on the way
        raise InputError(f"cannot create {what} {target}: {parent} or a folder above it is a file") from None
    except OSError as exc:
        raise InputError(f"cannot create {what} {target}: {os_reason(exc)}") from None
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"cannot create {what} {target}: {parent} is not writable")
    return target


@contextlib.contextmanager
def output_lock(target: str | Path, what: str = "output directory") -> Iterator[None]:
    """Hold an exclusive lock on ``target`` (a ``.NAME.lock`` file beside it) or fail at once."""
    target = Path(target)
    lock_path = target.parent / f".{target.name}.lock"
    while True:
        try:
            fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise InputError(_describe(exc, lock_path)) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise InputError(f"{what} {target} is being written by another process (lock {lock_path})") from None
        # the holder before us may have unlinked the file after we opened it: lock the file that is there
        try:
            same = os.fstat(fd).st_ino == os.stat(lock_path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        yield
    finally:
        with contextlib.suppress(OSError):
            os.unlink(lock_path)  # unlink while still holding it, so no one locks a file about to vanish
        os.close(fd)


@contextlib.contextmanager
def atomic_output_dir(target: str | Path, *, force: bool = False, what: str = "output directory") -> Iterator[Path]:
    """Yield an empty temporary directory beside ``target``; on success it replaces ``target``.

    On any exception (including KeyboardInterrupt) the temporary directory is removed and
    ``target`` keeps its previous content. OS errors become one-line InputErrors.
    """
    target = Path(target)
    if target.name in ("", ".."):  # "--out ." or "..": name the folder, so its siblings can be made
        target = target.resolve()
    check_output_dir(target, force=force, what=what)
    with output_lock(target, what):
        check_output_dir(target, force=force, what=what)  # again, now that no one else writes
        for stale in target.parent.glob(f".{target.name}.[to][ml][pd]-*"):
            # left by a writer that was killed (SIGKILL, power loss); we hold the lock, so none is live
            shutil.rmtree(stale, ignore_errors=True)
        try:
            tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.tmp-", dir=target.parent))
        except OSError as exc:
            raise InputError(_describe(exc, target)) from None
        try:
            try:
                yield tmp
            except OSError as exc:
                where = Path(str(exc.filename).replace(str(tmp), str(target))) if exc.filename else target
                raise InputError(_describe(exc, where)) from None
            except InputError as exc:
                # name the file the user asked for, not its temporary twin
                raise InputError(str(exc).replace(str(tmp), str(target))) from None
            _replace(tmp, target)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise


def _replace(tmp: Path, target: Path) -> None:
    """Rename ``tmp`` to ``target``; an existing ``target`` is moved aside first and removed after."""
    old = None
    try:
        if target.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
            os.rename(target, old / target.name)
        os.rename(tmp, target)
    except OSError as exc:
        if old is not None and (old / target.name).exists() and not target.exists():
            os.rename(old / target.name, target)  # put the previous content back
        raise InputError(_describe(exc, target)) from None
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
