"""Read .npz files whose entries are pickled objects (GRAB's nested dicts) without running code.

numpy stores an object array as a pickle inside the .npy member; ``np.load(allow_pickle=True)``
would unpickle it with the full pickle machinery, which can import and call anything. Here the
pickle is read by an Unpickler whose ``find_class`` admits only what numpy arrays and plain
containers need: array reconstruction, dtypes, numpy scalars, and builtins dict/list/str/int/float/
tuple. Anything else raises :class:`UnsafeFileError` naming the refused global.

In ``body`` because the body loaders read SMPL-X releases with it first; the GRAB reader
(``data.grab``, a layer that already reads the body) uses it too.
"""

from __future__ import annotations

import io
import os
import pickle
import zipfile
from pathlib import Path
from struct import error as struct_error  # truncated headers
from typing import Any
from zlib import error as zlib_error  # corrupt deflate streams

import numpy as np

from ..errors import InputError, UnsafeFileError
from ..limits import MAX_ARRAY_BYTES

_reconstruct: Any = np.ndarray.__reduce__(np.zeros(1))[0]       # numpy.(_)core.multiarray._reconstruct
_scalar = np.float64(1.0).__reduce__()[0]                    # numpy.(_)core.multiarray.scalar


def _nbytes(shape, dtype) -> int:
    """Bytes an array of ``shape`` and ``dtype`` would take; InputError for a malformed shape."""
    try:
        dims = (int(shape),) if np.isscalar(shape) else tuple(int(x) for x in shape)  # type: ignore[arg-type]  # a numpy scalar
        itemsize = np.dtype(dtype).itemsize
    except (TypeError, ValueError) as e:
        raise InputError(f"malformed array header ({e})") from e
    if any(x < 0 for x in dims):
        raise InputError(f"malformed array shape {dims}")
    return int(np.prod(dims, dtype=object)) * max(itemsize, 1)


def _check_size(shape, dtype) -> None:
    n = _nbytes(shape, dtype)
    if n > MAX_ARRAY_BYTES:
        raise InputError(f"an array of shape {tuple(np.atleast_1d(shape).tolist())} and type "
                         f"{np.dtype(dtype)} would take {n / 2 ** 30:.3g} GB; arrays are read up "
                         f"to {MAX_ARRAY_BYTES / 2 ** 30:g} GB")


def _sized_reconstruct(subtype, shape, dtype):
    """numpy's ``_reconstruct`` (which allocates ``shape`` at once), after a size check: a crafted
    pickle asking for a 931 GiB array must not reach the allocator."""
    _check_size(shape, dtype)
    return _reconstruct(subtype, shape, dtype)


_ALLOWED_NUMPY = {
    "_reconstruct": _sized_reconstruct, "scalar": _scalar, "ndarray": np.ndarray, "dtype": np.dtype,
}
_NUMPY_MODULES = {"numpy.core.multiarray", "numpy._core.multiarray", "numpy", "numpy.core.numeric",
                  "numpy._core.numeric"}
_ALLOWED_BUILTINS = {"dict": dict, "list": list, "str": str, "int": int, "float": float, "tuple": tuple}


class RestrictedUnpickler(pickle.Unpickler):
    """Unpickler that can rebuild numpy arrays and plain containers, and nothing else."""

    def find_class(self, module: str, name: str):
        if module in _NUMPY_MODULES and name in _ALLOWED_NUMPY:
            return _ALLOWED_NUMPY[name]
        if module == "numpy.dtypes" and name.endswith("DType"):
            # numpy 2 pickles dtypes via their DType classes; those are plain type objects
            import numpy.dtypes as nd
            cls = getattr(nd, name, None)
            if isinstance(cls, type):
                return cls
        if module in ("builtins", "__builtin__") and name in _ALLOWED_BUILTINS:
            return _ALLOWED_BUILTINS[name]
        raise UnsafeFileError(f"refused to unpickle '{module}.{name}': only numpy arrays, dicts, "
                              "lists, strings and numbers are allowed in these files")


def restricted_loads(data: bytes):
    """Unpickle ``data`` with :class:`RestrictedUnpickler`."""
    return RestrictedUnpickler(io.BytesIO(data), encoding="latin1").load()


def _read_npy(fp, allow_objects: bool = True) -> np.ndarray:
    """One .npy member: plain arrays directly (size checked against the header before reading),
    object arrays through the restricted unpickler (or UnsafeFileError without ``allow_objects``)."""
    version = np.lib.format.read_magic(fp)
    if version == (1, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_1_0(fp, max_header_size=10000)
    else:
        shape, fortran, dtype = np.lib.format.read_array_header_2_0(fp, max_header_size=10000)
    if dtype.hasobject:
        if not allow_objects:
            raise UnsafeFileError("a pickled object; pickles can run code, so it was not loaded")
        obj = RestrictedUnpickler(fp, encoding="latin1").load()
        return np.asarray(obj) if not isinstance(obj, np.ndarray) else obj
    _check_size(shape, dtype)
    count = int(np.prod(shape)) if shape else 1
    data = fp.read(count * dtype.itemsize)
    if len(data) != count * dtype.itemsize:
        raise EOFError(f"array data truncated ({len(data)} of {count * dtype.itemsize} bytes)")
    arr = np.frombuffer(data, dtype=dtype, count=count)
    if fortran:
        return arr.reshape(shape[::-1]).transpose().copy()
    return arr.reshape(shape).copy()


def load_npz_restricted(path: str | os.PathLike, allow_objects: bool = True) -> dict[str, object]:
    """All entries of an .npz; 0-d object arrays are unwrapped (GRAB's nested dicts come out as dicts).

    Raises InputError naming the file (and entry) if the archive is truncated or unreadable or an
    array is larger than ``limits.MAX_ARRAY_BYTES``, and UnsafeFileError if an entry would need
    anything beyond arrays, dicts, lists, strings, numbers (any object entry without
    ``allow_objects``).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: file not found")
    out: dict[str, object] = {}
    try:
        with zipfile.ZipFile(path) as zf:
            for member in zf.namelist():
                key = member[:-4] if member.endswith(".npy") else member
                try:
                    with zf.open(member) as f:
                        arr = _read_npy(f, allow_objects)
                except UnsafeFileError as e:
                    raise UnsafeFileError(f"{path}: entry '{key}': {e}") from e
                except InputError as e:
                    raise InputError(f"{path}: entry '{key}': {e}") from e
                except MemoryError:
                    raise InputError(f"{path}: entry '{key}' is too large to load") from None
                except RecursionError:
                    raise InputError(f"{path}: entry '{key}' nests too deeply") from None
                except (EOFError, ValueError, zipfile.BadZipFile, OSError, pickle.UnpicklingError,
                        AttributeError, IndexError, TypeError, KeyError, struct_error,
                        NotImplementedError, zlib_error) as e:
                    raise InputError(f"{path}: entry '{key}' is truncated or corrupt "
                                     f"({type(e).__name__}: {e})") from e
                if isinstance(arr, np.ndarray) and arr.dtype == object and arr.shape == ():
                    arr = arr.item()
                out[key] = arr
    except zipfile.BadZipFile as e:
        complete, cut = scan_local_entries(path)
        if cut is not None:
            raise InputError(f"{path}: the file is truncated: entry '{cut}' is cut off "
                             f"(complete entries: {complete})") from e
        raise InputError(f"{path}: not a readable .npz archive (truncated or not a zip: {e})") from e
    return out


def scan_local_entries(path: str | os.PathLike) -> tuple[list[str], str | None]:
    """Walk a zip's local headers (for archives whose directory at the end is missing).

    Returns the names of complete entries and the name of the first entry cut off (or None).
    """
    import struct
    data = Path(path).read_bytes()
    pos, done = 0, list[str]()
    while pos + 30 <= len(data) and data[pos:pos + 4] == b"PK\x03\x04":
        (_, _, flags, _, _, _, _, csize, _, nlen, xlen) = struct.unpack("<IHHHHHIIIHH", data[pos:pos + 30])
        name = data[pos + 30:pos + 30 + nlen].decode("utf-8", "replace")
        key = name[:-4] if name.endswith(".npy") else name
        if csize == 0xFFFFFFFF:  # zip64 (numpy writes these): sizes live in the extra field
            extra = data[pos + 30 + nlen:pos + 30 + nlen + xlen]
            i = 0
            while i + 4 <= len(extra):
                hid, hlen = struct.unpack("<HH", extra[i:i + 4])
                if hid == 1 and hlen >= 16:
                    csize = struct.unpack("<Q", extra[i + 12:i + 20])[0]
                    break
                i += 4 + hlen
        if csize == 0xFFFFFFFF or flags & 0x08:  # sizes after the data: cannot tell
            return done, None
        end = pos + 30 + nlen + xlen + csize
        if end > len(data):
            return done, key
        done.append(key)
        pos = end
    return done, None
