"""The learned models an evaluation loads, told apart by content: SHA-256 for the records, and a
stat stamp to notice a file rewritten while the evaluation runs (its later episodes would load the
new model under the old hash)."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from activenav.errors import InputError


def file_digest(path: Path) -> str | None:
    """SHA-256 of a checkpoint's bytes; None when it cannot be read (the agent built next says why)."""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def file_stamp(path: Path) -> tuple[int, int, int] | None:
    """(size, modification time in ns, inode) of a file; None when it cannot be read."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_size, st.st_mtime_ns, st.st_ino


def digest_and_stamp(path: Path) -> tuple[str | None, tuple[int, int, int] | None]:
    """The file's SHA-256 and its stamp, taken so that the two describe the same content (the
    stamp before and after hashing must agree, else it was being written: one line)."""
    before = file_stamp(path)
    digest = file_digest(path)
    if file_stamp(path) != before:
        raise InputError(path, "changed while it was being read; run again once it is written")
    return digest, before


def check_unchanged(path: Path, stamp: tuple[int, int, int] | None) -> None:
    """InputError when `path` is no longer the file `stamp` was taken of."""
    if file_stamp(path) != stamp:
        raise InputError(path, "was replaced or rewritten while the evaluation ran: its results would mix two "
                               "models; run again (finished episodes are kept)")
