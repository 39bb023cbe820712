"""Read a `torch.save` checkpoint into numpy arrays without importing torch.

Why: an evaluation worker that runs the EXPO camera policy needs its ~1.3 M weights, not the
~230 MB that importing torch adds to every process (activenav.camera.expo_policy runs the
network's forward pass in numpy). The reader follows torch's zip serialisation, the format
`torch.save` has written since torch 1.6 (torch/serialization.py): a zip archive whose one top
folder holds `data.pkl` (a pickle whose tensors are persistent ids
`('storage', <Storage class>, key, location, numel)`, rebuilt by
`torch._utils._rebuild_tensor_v2(storage, offset, size, stride, ...)`), the storages' raw bytes
as `data/<key>` and the byte order in `byteorder`.

Safety: as `torch.load(weights_only=True)`, only plain containers, numbers, strings and tensors
are accepted; the unpickler resolves no global besides `collections.OrderedDict`, the tensor
rebuild function and the storage classes, so a checkpoint cannot run code.
"""

from __future__ import annotations

import io
import pickle
import zipfile
from collections import OrderedDict
from pathlib import Path

import numpy as np

from activenav.errors import CheckpointError

STORAGE_DTYPES = {
    "FloatStorage": np.float32, "DoubleStorage": np.float64, "HalfStorage": np.float16,
    "LongStorage": np.int64, "IntStorage": np.int32, "ShortStorage": np.int16,
    "CharStorage": np.int8, "ByteStorage": np.uint8, "BoolStorage": np.bool_,
}
"""torch storage class name -> numpy dtype of its elements."""


def _storage_class(name: str) -> type:
    """A marker class per storage type: what the pickle's persistent ids carry."""
    return type(name, (), {"dtype": np.dtype(STORAGE_DTYPES[name])})


_STORAGE_CLASSES = {name: _storage_class(name) for name in STORAGE_DTYPES}


def _rebuild_tensor(storage: np.ndarray, offset: int, size, stride, *_ignored) -> np.ndarray:
    """The tensor view (offset, size, stride in elements) of a storage, as its own array."""
    size, stride = tuple(int(s) for s in size), tuple(int(s) for s in stride)
    if any(s < 0 for s in size + stride) or offset < 0:
        raise pickle.UnpicklingError("negative tensor offset, size or stride")
    if all(size) and offset + sum((n - 1) * s for n, s in zip(size, stride)) >= storage.size:
        raise pickle.UnpicklingError("tensor reaches outside its storage")
    view = np.lib.stride_tricks.as_strided(storage[offset:], size, tuple(s * storage.itemsize for s in stride))
    return np.array(view)


class _Unpickler(pickle.Unpickler):
    def __init__(self, data: bytes, archive: zipfile.ZipFile, prefix: str, byteorder: str):
        super().__init__(io.BytesIO(data))
        self.archive, self.prefix, self.byteorder = archive, prefix, byteorder
        self.storages: dict[str, np.ndarray] = {}

    def find_class(self, module: str, name: str):
        """Only the globals a weights-only torch checkpoint needs (module docstring)."""
        if (module, name) == ("collections", "OrderedDict"):
            return OrderedDict
        if (module, name) == ("torch._utils", "_rebuild_tensor_v2"):
            return _rebuild_tensor
        if module == "torch" and name in _STORAGE_CLASSES:
            return _STORAGE_CLASSES[name]
        raise pickle.UnpicklingError(f"global {module}.{name} is not allowed in a weights-only checkpoint")

    def persistent_load(self, pid):
        if not (isinstance(pid, tuple) and len(pid) == 5 and pid[0] == "storage"):
            raise pickle.UnpicklingError("unknown persistent id")
        _, storage_type, key, _location, numel = pid
        if storage_type not in _STORAGE_CLASSES.values():
            raise pickle.UnpicklingError("unsupported storage type")
        key = str(key)
        if key not in self.storages:
            order = "<" if self.byteorder == "little" else ">"
            raw = self.archive.read(f"{self.prefix}data/{key}")
            array = np.frombuffer(raw, dtype=storage_type.dtype.newbyteorder(order))
            if array.size < int(numel):
                raise pickle.UnpicklingError(f"storage {key} holds {array.size} elements, {numel} expected")
            self.storages[key] = array.astype(storage_type.dtype, copy=False)
        return self.storages[key]


def read_torch_file(path: str | Path) -> object:
    """The object a `torch.save` zip file holds, tensors as numpy arrays; CheckpointError when the
    file is missing, not a torch zip file, truncated, or holds anything but weights-only data."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(path, "no such checkpoint file")
    try:
        with zipfile.ZipFile(path) as archive:
            pickles = [n for n in archive.namelist() if n.endswith("/data.pkl") and n.count("/") == 1]
            if len(pickles) != 1:
                raise CheckpointError(path, "not a readable checkpoint (no torch data.pkl)")
            prefix = pickles[0][: -len("data.pkl")]
            names = set(archive.namelist())
            byteorder = archive.read(prefix + "byteorder").decode() if prefix + "byteorder" in names else "little"
            return _Unpickler(archive.read(pickles[0]), archive, prefix, byteorder).load()
    except CheckpointError:
        raise
    except (zipfile.BadZipFile, pickle.UnpicklingError, EOFError, KeyError, ValueError, TypeError, OSError) as err:
        raise CheckpointError(path, f"not a readable checkpoint ({type(err).__name__})") from None
