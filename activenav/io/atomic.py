"""Files written so that nothing is half-written and no planted link is followed (the one place).

- `replacing(path, suffix)`: a context manager yielding a fresh temporary path in `path`'s folder
  (`tempfile.mkstemp`: a random name created with O_EXCL, so a link planted in advance cannot be
  at it); when the block ends normally the file is fsynced and `os.replace`d onto `path`, which
  replaces a link standing at `path` instead of writing through it; on an error it is removed.
  `suffix` keeps the extension writers that pick a format by name need (".png", ".npz").
- `write_text` / `write_bytes`: whole files through `replacing`.
- `open_append(path)`: a file descriptor for appending lines (results JSONL), opened with
  O_NOFOLLOW: a link at `path` is refused (OSError ELOOP), never appended through.
- `output_folder(path)`: the results folder of a command, created when missing, or one line
  saying why it cannot be.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from activenav.errors import InputError


@contextmanager
def replacing(path: str | Path, suffix: str = "") -> Iterator[Path]:
    path = Path(path)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{suffix}", dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        try:  # mkstemp makes 0600: keep the mode of the file replaced, else what open() would give
            mode = os.stat(path, follow_symlinks=False).st_mode & 0o777 if not path.is_symlink() else None
        except FileNotFoundError:
            mode = None
        os.chmod(tmp, mode if mode is not None else 0o666 & ~_umask())
        os.replace(tmp, path)
        folder = os.open(path.parent, os.O_RDONLY)
        try:  # the rename itself survives a crash
            os.fsync(folder)
        finally:
            os.close(folder)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _umask() -> int:
    """The process umask (read by setting it and back: the CLI writes from one thread)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_bytes(path: str | Path, data: bytes) -> None:
    with replacing(path) as tmp:
        tmp.write_bytes(data)


def write_text(path: str | Path, text: str) -> None:
    write_bytes(path, text.encode("utf-8"))


def open_append(path: str | Path, mode: int = 0o644) -> int:
    return os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_NOFOLLOW, mode)


def output_folder(path: str | Path) -> Path:
    """`path` as a folder to write results in, created with its parents when missing; an
    InputError (one line) when it cannot be: a file is there or above it, no permission, a
    read-only or virtual filesystem."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise InputError(path, "is a file, not a folder for results") from None
    except OSError as err:
        raise InputError(path, f"cannot create the results folder ({err.strerror})") from None
    if not os.access(path, os.W_OK):
        raise InputError(path, "results folder is not writable")
    return path
