"""Test-lab MATLAB exports (Simcenter Testlab ``Signal`` structs): v5 read/write, v7.3 read.

Layout (docs/ecosystem.md): variables ``Signal`` (or ``Signal_0``, ``Signal_1``, ... one per
quantity group) with ``x_values.{start_value, increment, number_of_values,
quantity.label}``, ``y_values.values`` (N × C), ``y_values.quantity.label`` (unit) and
``function_record.name`` (channel names). Level-5 files (MathWorks, "MAT-File Format",
2019) are read and written with :mod:`scipy.io`; v7.3 files are HDF5 (The HDF Group) with
MATLAB's conventions — structs as groups, arrays transposed (column-major), ``char`` as
uint16, cells as object references — and are read through h5py.

Writing groups channels of equal rate, length, start, unit and quantity into one ``Signal_k``
(``Signal`` when there is one group); the quantity name is kept in
``y_values.quantity.info``. Gaps travel as NaN.
"""

from __future__ import annotations

import re
import struct
import zlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from epicycle.acquisition.base import MAX_CHANNELS, MAX_SAMPLES_PER_CHANNEL, ReadOptions
from epicycle.acquisition.units import make_channel, snap_rate_hz
from epicycle.core import QUANTITIES, Channel, Recording
from epicycle.errors import AcquisitionError, CorruptFileError

SIGNAL_NAME = re.compile(r"^Signal(_\d+)?$")
#: Nesting depth accepted in a v7.3 file (structs in structs; a cycle of references stops here).
MAX_DEPTH = 16
_V5_VERSION = b"\x01\x00"


def sniff(head: bytes) -> bool:
    """True for a Level-5 MAT-file: 116-byte text header, version 0x0100, endian IM/MI."""
    if len(head) < 128 or not head.startswith(b"MATLAB"):
        return False
    version = head[124:126]
    endian = head[126:128]
    return endian in (b"IM", b"MI") and version in (_V5_VERSION, _V5_VERSION[::-1])


def _field(obj: Any, name: str, where: str) -> Any:
    if not isinstance(obj, Mapping) or name not in obj:
        raise AcquisitionError(f"{where}: missing field {name!r} of a Testlab Signal struct")
    return obj[name]


def _text(value: Any) -> str:
    if isinstance(value, str):
        return value
    arr = np.asarray(value)
    return "" if arr.size == 0 else str(arr.flat[0])


def _names(record: Any, count: int, var: str) -> list[str]:
    raw = record.get("name") if isinstance(record, Mapping) else None
    if raw is None:
        names: list[str] = []
    elif isinstance(raw, str):
        names = [raw]
    else:
        names = [_text(v) for v in np.asarray(raw, dtype=object).ravel()]
    if len(names) != count or not all(names):
        return [f"{var}_{k}" for k in range(count)]
    return names


def _units(quantity: Any, count: int) -> list[str]:
    label = quantity.get("label", "") if isinstance(quantity, Mapping) else ""
    if isinstance(label, str):
        return [label] * count
    labels = [_text(v) for v in np.asarray(label, dtype=object).ravel()]
    return labels if len(labels) == count else [""] * count


def _matrix(values: Any, n: int, where: str) -> np.ndarray:
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise CorruptFileError(where, "y_values.values", f"not a numeric array: {err}") from err
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise CorruptFileError(where, "y_values.values", f"shape {arr.shape} is not N x C")
    if arr.shape[0] != n and arr.shape[1] == n:
        arr = arr.T
    if arr.shape[0] != n:
        raise CorruptFileError(
            where, "y_values.values", f"{arr.shape[0]} rows, number_of_values says {n}"
        )
    return arr


def signal_channels(var: str, signal: Any, where: str) -> list[Channel]:
    """Channels of one Testlab ``Signal`` struct (a nested mapping as loaded from v5 or v7.3)."""
    x = _field(signal, "x_values", where)
    y = _field(signal, "y_values", where)
    n = int(np.asarray(_field(x, "number_of_values", where)).ravel()[0])
    if not 0 < n <= MAX_SAMPLES_PER_CHANNEL:
        raise CorruptFileError(where, f"{var}.x_values", f"number_of_values = {n}")
    inc = float(np.asarray(_field(x, "increment", where)).ravel()[0])
    if not np.isfinite(inc) or inc <= 0:
        raise CorruptFileError(where, f"{var}.x_values", f"increment {inc!r} is not positive")
    t0 = float(np.asarray(x.get("start_value", 0.0)).ravel()[0])
    values = _matrix(_field(y, "values", where), n, where)
    if values.shape[1] > MAX_CHANNELS:
        raise CorruptFileError(where, var, f"{values.shape[1]} channels")
    quantity = y.get("quantity", {})
    units = _units(quantity, values.shape[1])
    info = quantity.get("info", "") if isinstance(quantity, Mapping) else ""
    stated = _text(info) if _text(info) in QUANTITIES else None
    names = _names(signal.get("function_record", {}), values.shape[1], var)
    fs_hz = snap_rate_hz(inc, significant_digits=12)
    return [
        make_channel(name, values[:, k], fs_hz, units[k], quantity=stated, t0_s=t0)
        for k, name in enumerate(names)
    ]


def recording_from_variables(variables: Mapping[str, Any], path: Path, fmt: str) -> Recording:
    """A recording from the ``Signal*`` variables of a loaded MAT-file."""
    names = sorted((k for k in variables if SIGNAL_NAME.match(k)), key=_signal_order)
    if not names:
        raise AcquisitionError(
            f"{path}: no Testlab 'Signal' variable (variables: {sorted(variables)[:20]})"
        )
    channels: list[Channel] = []
    for var in names:
        channels.extend(signal_channels(var, variables[var], str(path)))
    return Recording(channels, source=str(path), metadata={"format": fmt, "variables": names})


def _signal_order(name: str) -> int:
    suffix = name.partition("_")[2]
    return int(suffix) if suffix else -1


#: Level-5 data types (MAT-File Format, Table 1-1): miINT8 ... miUTF32, miMATRIX=14.
MI_TYPES = frozenset({1, 2, 3, 4, 5, 6, 7, 9, 12, 13, 14, 15, 16, 17, 18})
MI_INT32, MI_UINT32, MI_MATRIX, MI_COMPRESSED = 5, 6, 14, 15
#: mxCLASS values 1..15 (cell, struct, object, char, sparse, double, ..., uint64).
MX_CLASSES = range(1, 16)
#: Numeric mxCLASS values (double ... uint64) and the complex bit of the array flags.
MX_NUMERIC = range(6, 16)
MX_COMPLEX_FLAG = 0x0800
#: Bytes per element of the numeric data types.
MI_ITEMSIZE = {1: 1, 2: 1, 3: 2, 4: 2, 5: 4, 6: 4, 7: 4, 9: 8, 12: 8, 13: 8}


class _V5Walker:
    """Checks every tag of a Level-5 MAT-file before scipy parses it.

    scipy's C reader trusts the data-type field of each tag and crashes the interpreter
    (SIGSEGV/SIGBUS, found by fuzzing) on an invalid one, so every data element, nested
    matrices and compressed elements included, is bounds- and type-checked here.
    """

    def __init__(self, path: Path, order: str) -> None:
        self.path = str(path)
        self.order = order

    def fail(self, pos: int, reason: str) -> CorruptFileError:
        return CorruptFileError(self.path, pos, reason)

    def tag(self, buf: bytes, pos: int, end: int) -> tuple[int, int, int, int]:
        """``(type, nbytes, data_start, next_element)`` of the element at ``pos``."""
        if pos + 8 > end:
            raise self.fail(pos, "data element tag runs past its container")
        first, second = struct.unpack(self.order + "II", buf[pos : pos + 8])
        if first >> 16:  # small data element: size in the upper half, data in 4 bytes
            kind, size = first & 0xFFFF, first >> 16
            if size > 4:
                raise self.fail(pos, f"small data element of {size} bytes")
            return kind, size, pos + 4, pos + 8
        start = pos + 8
        if start + second > end:
            raise self.fail(pos, f"element of {second} bytes runs past its container")
        return first, second, start, start + second + (-second % 8)

    def elements(self, buf: bytes, pos: int, end: int, depth: int) -> list[tuple[int, int, int]]:
        if depth > MAX_DEPTH:
            raise self.fail(pos, "matrices nested too deep")
        out = []
        while pos < end:
            kind, size, start, nxt = self.tag(buf, pos, end)
            if kind not in MI_TYPES:
                raise self.fail(pos, f"invalid data type {kind}")
            if kind == MI_MATRIX:
                self.matrix(buf, start, start + size, depth + 1)
            elif kind == MI_COMPRESSED:
                self.compressed(buf[start : start + size], pos, depth)
            out.append((kind, size, start))
            pos = nxt
        return out

    def matrix(self, buf: bytes, start: int, end: int, depth: int) -> None:
        parts = self.elements(buf, start, end, depth)
        if not parts:
            return  # an empty matrix
        if len(parts) < 3 or parts[0][:2] != (MI_UINT32, 8) or parts[1][0] != MI_INT32:
            raise self.fail(start, "matrix lacks array flags, dimensions and name")
        flags = struct.unpack(self.order + "I", buf[parts[0][2] : parts[0][2] + 4])[0]
        dims = np.frombuffer(buf, self.order + "i4", parts[1][1] // 4, parts[1][2])
        if flags & 0xFF not in MX_CLASSES or dims.size < 2 or np.any(dims < 0):
            raise self.fail(start, f"array class {flags & 0xFF} or dimensions {dims.tolist()}")
        if float(np.prod(dims.astype(np.float64))) > MAX_SAMPLES_PER_CHANNEL * 8:
            raise self.fail(start, f"dimensions {dims.tolist()} are too large")
        if not self._content_ok(buf, parts, flags, dims):
            raise self.fail(start, f"array of class {flags & 0xFF}: content does not match")

    def _content_ok(
        self, buf: bytes, parts: list[tuple[int, int, int]], flags: int, dims: np.ndarray
    ) -> bool:
        """Sub-element counts and sizes that scipy's C reader takes on trust."""
        count = int(np.prod(dims.astype(np.int64)))
        cls, data = flags & 0xFF, parts[3:]
        if count == 0 or cls in (3, 5):  # empty, object, sparse: scipy checks these itself
            return True
        if cls == 1:  # cell: one matrix per element
            return len(data) == count and all(kind == MI_MATRIX for kind, _, _ in data)
        if cls == 2:  # struct: name length, names, one matrix per field per element
            return len(data) >= 2 and self._struct_ok(buf, data, count)
        if cls == 4:  # char: fixed-width code units, or UTF-8 (at least a byte each)
            return len(data) == 1 and _char_size_ok(*data[0][:2], count)
        wanted = 2 if flags & MX_COMPLEX_FLAG else 1
        return len(data) == wanted and all(
            size == count * MI_ITEMSIZE.get(kind, -1) for kind, size, _ in data
        )

    def _struct_ok(self, buf: bytes, data: list[tuple[int, int, int]], count: int) -> bool:
        kind, size, at = data[0]
        if kind != MI_INT32 or size != 4:
            return False
        length = struct.unpack(self.order + "i", buf[at : at + 4])[0]
        if not 0 < length <= 64 or data[1][1] % length:
            return False
        fields = data[2:]
        return len(fields) == count * (data[1][1] // length) and all(
            k == MI_MATRIX for k, _, _ in fields
        )

    def compressed(self, blob: bytes, pos: int, depth: int) -> None:
        inflater = zlib.decompressobj()
        try:
            inner = inflater.decompress(blob, MAX_SAMPLES_PER_CHANNEL)
        except zlib.error as err:
            raise self.fail(pos, f"bad compressed element: {err}") from err
        self.elements(inner, 0, len(inner), depth + 1)


def _char_size_ok(kind: int, size: int, count: int) -> bool:
    if kind == 16:  # miUTF8
        return size >= count
    unit = {17: 2, 18: 4}.get(kind, MI_ITEMSIZE.get(kind, -1))
    return size == count * unit


def _check_v5(path: Path) -> None:
    data = path.read_bytes()
    if len(data) < 128 or data[126:128] not in (b"IM", b"MI"):
        raise CorruptFileError(str(path), 126, "no Level-5 MAT-file header")
    walker = _V5Walker(path, "<" if data[126:128] == b"IM" else ">")
    walker.elements(data, 128, len(data), 0)


def read(path: Path, options: ReadOptions) -> Recording:
    """Read a Level-5 Testlab MATLAB export.

    Raises
    ------
    CorruptFileError
        scipy cannot parse the file, or a ``Signal`` struct is inconsistent.
    AcquisitionError
        No ``Signal`` variable, or a required struct field is missing.
    """
    from scipy.io import loadmat

    try:
        _check_v5(path)
        variables = loadmat(str(path), simplify_cells=True)
    except CorruptFileError:
        raise
    except Exception as err:  # scipy raises ValueError, TypeError, zlib/struct errors
        raise CorruptFileError(str(path), None, f"not a readable MAT-file: {err}") from err
    return recording_from_variables(variables, path, "mat-v5")


def _groups(rec: Recording) -> list[list[Channel]]:
    groups: dict[tuple[float, int, float, str, str], list[Channel]] = {}
    for ch in rec.channels.values():
        groups.setdefault((ch.fs_hz, ch.n_samples, ch.t0_s, ch.unit, ch.quantity), []).append(ch)
    return list(groups.values())


def _signal_struct(chans: list[Channel]) -> dict[str, Any]:
    head = chans[0]
    return {
        "x_values": {
            "start_value": head.t0_s,
            "increment": 1.0 / head.fs_hz,
            "number_of_values": float(head.n_samples),
            "quantity": {"label": "s"},
        },
        "y_values": {
            "values": np.column_stack([c.samples for c in chans]),
            "quantity": {"label": head.unit, "info": head.quantity},
        },
        "function_record": {"name": np.array([c.name for c in chans], dtype=object)},
    }


def write(recording: Recording, path: Path) -> None:
    """Write a Level-5 MAT-file in the Testlab ``Signal`` layout (one struct per group)."""
    from scipy.io import savemat

    groups = _groups(recording)
    if not groups:
        raise AcquisitionError(f"{path}: the recording has no channels")
    if len(groups) == 1:
        variables = {"Signal": _signal_struct(groups[0])}
    else:
        variables = {f"Signal_{k}": _signal_struct(g) for k, g in enumerate(groups)}
    savemat(str(path), variables, do_compression=False, oned_as="column")


def _h5_char(data: np.ndarray) -> str:
    return "".join(chr(int(c)) for c in np.asarray(data).T.ravel())


def _h5_value(h5: Any, obj: Any, depth: int) -> Any:
    import h5py

    if depth > MAX_DEPTH:
        raise CorruptFileError(h5.filename, obj.name, "structs nested too deep")
    if isinstance(obj, h5py.Group):
        return {k: _h5_value(h5, obj[k], depth + 1) for k in obj}
    cls = obj.attrs.get("MATLAB_class", b"")
    cls = cls.decode() if isinstance(cls, bytes) else str(cls)
    if int(np.prod(obj.shape, dtype=np.float64)) > MAX_SAMPLES_PER_CHANNEL * 8:
        raise CorruptFileError(h5.filename, obj.name, f"dataset shape {obj.shape} is too large")
    if obj.attrs.get("MATLAB_empty"):
        return "" if cls == "char" else np.zeros(0)
    data = obj[()]
    if cls == "char":
        return _h5_char(data)
    if cls == "cell":
        return [_h5_value(h5, h5[ref], depth + 1) for ref in np.asarray(data).T.ravel()]
    return np.asarray(data).T


def read_v73(path: Path, options: ReadOptions) -> Recording:
    """Read a MATLAB v7.3 (HDF5) Testlab export (called by :mod:`epicycle.acquisition.hdf5`).

    Raises
    ------
    CorruptFileError
        The HDF5 structure cannot be read or a ``Signal`` struct is inconsistent.
    AcquisitionError
        No ``Signal`` variable.
    """
    import h5py

    with h5py.File(path, "r") as h5:
        names = [k for k in h5 if SIGNAL_NAME.match(k)]
        variables = {k: _h5_value(h5, h5[k], 0) for k in names}
    return recording_from_variables(variables, path, "mat-v7.3")
