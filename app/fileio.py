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
        raise PsmlabError(f"cannot write {path}: {_folder_error(folder, exc)}") from None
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


def _folder_error(folder: Path, exc: OSError) -> str:
    """Why the folder could not be made. mkdir(parents=True) says "File exists" (or "Not a
    directory") where a regular file stands on the way (``--out ok.png/x.png``): name that file."""
    if isinstance(exc, (FileExistsError, NotADirectoryError)):
        for place in (folder, *folder.parents):
            if os.path.exists(place) and not os.path.isdir(place):
                return f"{place} is not a directory"
    return exc.strerror or str(exc)


def prepare_folder(folder) -> list[Path]:
    """Make ``folder`` and check that a file can be written in it, before work whose results go
    there (a bench run of an hour must not end in "cannot write"). Returns the folders it made,
    outermost first, for remove_made_folders should the work fail; a refusal leaves none of them."""
    folder = Path(folder)
    made = [p for p in (folder, *folder.parents) if not os.path.lexists(p)][::-1]
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".psmlab-write-check.", suffix=".tmp", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        remove_made_folders(made)
        raise PsmlabError(f"cannot write {folder}: {_folder_error(folder, exc)}") from None
    return made


def remove_made_folders(made) -> None:
    """Remove the folders prepare_folder made, innermost first, while they are empty."""
    for place in reversed(made):
        try:
            place.rmdir()
        except OSError:
            return  # not empty (something was written), or not there: keep it and its parents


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
