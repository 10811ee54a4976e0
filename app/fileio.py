"""Atomic file writes: a temporary file in the same folder, fsync, then rename.

A crash or a full disk mid-write leaves the old file whole; an unwritable place raises a
PsmlabError naming the path.
"""
import os
import tempfile
from pathlib import Path

from app.errors import PsmlabError


def atomic_write_bytes(path, data: bytes) -> Path:
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise PsmlabError(f"cannot write {path}: {exc.strerror or exc}") from None
    try:
        # mkstemp makes 0600 files; give the result the mode a plain open() would have.
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        if path.is_dir():
            raise PsmlabError(f"cannot write {path}: it is a directory")
        os.replace(tmp, path)
    except OSError as exc:
        _remove_quietly(tmp)
        raise PsmlabError(f"cannot write {path}: {exc.strerror or exc}") from None
    except BaseException:
        _remove_quietly(tmp)
        raise
    return path


def atomic_write_text(path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _remove_quietly(tmp):
    try:
        os.unlink(tmp)
    except OSError:
        pass
