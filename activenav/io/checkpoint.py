"""Versioned checkpoint files: every learned model and trainer state is one dict with a "format"
entry naming what it is and its version ("activenav-expo-v1", "activenav-occant-v1",
"activenav-occant-trainer-v1"), written atomically with `torch.save` and read back with torch's
weights-only loader or, where torch is not to be imported, `tensorfile.read_torch_file`. What the
payload holds is the owner's (camera.expo, planners.occant, learn.occant_train); a file that is
missing, unreadable or of another format is a one-line CheckpointError naming it.
"""

from __future__ import annotations

from pathlib import Path

from activenav.errors import CheckpointError
from activenav.io.atomic import replacing


def write_checkpoint(path: str | Path, fmt: str, payload: dict) -> None:
    """Write {"format": fmt, **payload} to `path` atomically."""
    import torch

    with replacing(path) as tmp:
        torch.save({"format": fmt, **payload}, tmp)


def read_checkpoint(path: str | Path, fmt: str, what: str, without_torch: bool = False) -> dict:
    """The payload dict of a checkpoint of format `fmt` (tensors and plain Python values only;
    numpy arrays instead of tensors when `without_torch`). `what` names the kind in the error
    ("an EXPO")."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(path, "no such checkpoint file")
    if without_torch:
        from activenav.io.tensorfile import read_torch_file

        payload = read_torch_file(path)
    else:
        import torch

        try:
            payload = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as err:  # torch raises many types for truncated or foreign files
            raise CheckpointError(path, f"not a readable checkpoint ({type(err).__name__})") from None
    if not isinstance(payload, dict) or payload.get("format") != fmt:
        raise CheckpointError(path, f"not {what} checkpoint (format is not {fmt!r})")
    return payload
