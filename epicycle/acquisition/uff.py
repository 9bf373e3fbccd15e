"""UFF/UNV time histories: dataset 58 (ASCII) and 58b (binary), read and written via pyuff.

The Universal File Format (SDRC I-DEAS, now Siemens; "Universal Dataset Number 58: Function
at Nodal DOF") frames each dataset by ``-1`` lines. A test-lab export is dataset 151
(header), 164 (units) and one dataset 58/58b per channel; record 6 holds the function type
(1 = time response), record 7 the ordinate data type, number of points, abscissa spacing,
start and increment, records 8–11 the axis types (12 acceleration, 17 time, 19 rpm, ...) and
unit labels. Parsing is delegated to pyuff 2.5.8 (Slavič et al., ladisk/pyuff) with its
known pitfalls handled here (docs/ecosystem.md):

* framing and point counts are checked by us, since pyuff silently drops an unterminated
  final dataset and reads whatever a truncated block holds;
* the increment is stored with 6 significant digits (``%13.5e``), so rates are snapped to
  standard DAQ rates (:func:`~epicycle.acquisition.units.snap_rate_hz`);
* writing deletes the file, then appends one dataset per call (several 58b sets in one
  ``overwrite`` call corrupt the file), always with even abscissa spacing and 10-character
  entity names.

Channel names are taken from ID line 1 (else the response entity name); the quantity from
the ordinate axis label or type; units from the ordinate unit label (the axis type's SI unit
when the label is empty).
"""

from __future__ import annotations

import gc
import logging
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from epicycle.acquisition.base import MAX_CHANNELS, MAX_SAMPLES_PER_CHANNEL, ReadOptions
from epicycle.acquisition.units import SI_UNIT_OF, make_channel, snap_rate_hz
from epicycle.core import QUANTITIES, Channel, Recording
from epicycle.errors import AcquisitionError, CorruptFileError

log = logging.getLogger(__name__)

#: Dataset-58 function type of a time response.
FUNC_TIME_RESPONSE = 1
#: Specific data types of dataset-58 axes (record 8–11 field 1) and the quantity they carry.
AXIS_QUANTITY: dict[int, str] = {
    3: "strain",
    8: "displacement",
    9: "force",
    11: "velocity",
    12: "acceleration",
    13: "force",
    19: "speed",
}
QUANTITY_AXIS: dict[str, int] = {
    "strain": 3,
    "displacement": 8,
    "velocity": 11,
    "acceleration": 12,
    "force": 13,
    "speed": 19,
}
_DELIMITER = b"    -1"
_BLANK = ("", "NONE")
#: Lines before the binary block of a 58b dataset: the "-1" line, the "58b" line, 11 more.
HEADER_LINES_58B = 13


def _tag_offsets(data: bytes) -> list[int]:
    """Offsets of the ``-1`` delimiter lines, by the rule of pyuff.UFF.refresh.

    ``"    -1"`` followed by an end of line, 74 blanks or the end of the file.
    """
    out = []
    ind = data.find(_DELIMITER)
    while ind != -1:
        after = data[ind + 6 : ind + 7]
        if after in (b"", b"\n", b"\r") or data[ind + 6 : ind + 80] == b" " * 74:
            out.append(ind)
        ind = data.find(_DELIMITER, ind + 1)
    return out


def _blocks(data: bytes, path: Path) -> list[tuple[int, int]]:
    """Byte ranges ``[open, close)`` of the datasets; every opening line must be closed."""
    tags = _tag_offsets(data)
    if not tags:
        raise CorruptFileError(str(path), 0, "no '    -1' dataset delimiter: not a UFF file")
    if len(tags) % 2:
        raise CorruptFileError(
            str(path), tags[-1], "dataset is not closed by a '-1' line (truncated file?)"
        )
    if len(tags) // 2 > MAX_CHANNELS + 2:
        raise CorruptFileError(str(path), None, f"{len(tags) // 2} datasets")
    return list(zip(tags[::2], tags[1::2], strict=True))


def _kind(data: bytes, block: tuple[int, int]) -> tuple[int, bool]:
    """Dataset number and binary flag from the line after the opening ``-1``."""
    start, end = block
    eol = data.find(b"\n", start, end)
    text = data[eol + 1 : min(eol + 8, end)].lstrip(b"\r\n") if eol >= 0 else b""
    try:
        number = int(text[:6])
    except ValueError:
        return 0, False
    return number, text[6:7].lower() == b"b"


def sniff(head: bytes) -> bool:
    """True when ``head`` starts like a UFF file (a ``-1`` delimiter line)."""
    return head.lstrip(b"\r\n").startswith(_DELIMITER)


def _parse(parse: Any, block: bytes | str, where: str, path: Path, **kw: Any) -> dict[str, Any]:
    try:
        ds = parse(block, **kw)
    except Exception as err:  # pyuff raises bare Exception
        raise CorruptFileError(str(path), where, f"unreadable dataset: {err}") from err
    if not isinstance(ds, dict):
        raise CorruptFileError(str(path), where, "unreadable dataset")
    return ds


def _header_end(data: bytes, start: int, end: int) -> int:
    pos = start
    for _ in range(HEADER_LINES_58B):
        pos = data.find(b"\n", pos, end)
        if pos < 0:
            return -1
        pos += 1
    return pos


def _binary_values(ds: dict[str, Any], raw: bytes, where: str, path: Path) -> np.ndarray:
    order = "<" if int(ds.get("byte_ordering", 1)) == 1 else ">"
    size = 8 if int(ds["ord_data_type"]) in (4, 6) else 4
    n_bytes = int(ds.get("n_bytes", 0))
    if n_bytes <= 0 or n_bytes % size or n_bytes > len(raw):
        raise CorruptFileError(
            str(path), where, f"binary block of {len(raw)} bytes, header announces {n_bytes}"
        )
    return np.frombuffer(raw, dtype=f"{order}f{size}", count=n_bytes // size).astype(np.float64)


def _dataset(data: bytes, block: tuple[int, int], binary: bool, where: str, path: Path,
             header_only: bool) -> dict[str, Any]:  # fmt: skip
    """Parse one dataset 58/58b with pyuff's parser; binary blocks are decoded by numpy.

    pyuff 2.5.8 unpacks 58b data with ``struct`` into Python floats (~300x slower than a
    plain numpy read, benchmarks/bench_acquisition.py), so its parser only sees the header.
    """
    from pyuff.datasets.dataset_58 import _extract58  # pyuff 2.5 (pinned) dataset parser

    start, end = block
    if not binary:
        return _parse(_extract58, data[start:end], where, path, header_only=header_only)
    head_end = _header_end(data, start, end)
    if head_end < 0:
        raise CorruptFileError(str(path), where, "58b header is shorter than 13 lines")
    ds = _parse(_extract58, data[start:head_end], where, path, header_only=True)
    if header_only:
        return ds
    values = _binary_values(ds, data[head_end:end], where, path)
    if int(ds.get("abscissa_spacing", 1)) == 0 and int(ds["ord_data_type"]) in (2, 4):
        ds["x"], values = values[0::2], values[1::2]
    ds["data"] = values
    return ds


def _name(ds: dict[str, Any], index: int) -> str:
    for key in ("id1", "rsp_ent_name"):
        text = str(ds.get(key, "")).strip()
        if text not in _BLANK:
            return text
    return f"set{index}"


def _unique(names: list[str]) -> list[str]:
    seen: dict[str, int] = {}
    out = []
    for name in names:
        count = seen.get(name, 0)
        seen[name] = count + 1
        out.append(name if count == 0 else f"{name}#{count}")
    return out


def _increment_s(ds: dict[str, Any], values: np.ndarray, where: str, path: Path) -> float:
    if int(ds.get("abscissa_spacing", 1)) == 1:
        inc = float(ds["abscissa_inc"])
    else:
        x = np.asarray(ds["x"], dtype=float)
        steps = np.diff(x)
        inc = float(np.median(steps)) if steps.size else 0.0
        if steps.size and np.max(np.abs(steps - inc)) > 1e-3 * abs(inc):
            raise AcquisitionError(f"{path} {where}: uneven abscissa, not a sampled time history")
    if not np.isfinite(inc) or inc <= 0:
        raise CorruptFileError(str(path), where, f"abscissa increment {inc!r} is not positive")
    return inc


def _check_points(ds: dict[str, Any], values: np.ndarray, where: str, path: Path) -> None:
    declared = int(ds["num_pts"])
    if not 0 < declared <= MAX_SAMPLES_PER_CHANNEL:
        raise CorruptFileError(str(path), where, f"header announces {declared} points")
    if values.size != declared:
        raise CorruptFileError(
            str(path), where, f"header announces {declared} points, the data hold {values.size}"
        )
    if np.iscomplexobj(values):
        raise AcquisitionError(f"{path} {where}: complex ordinate in a time response")


def _unit_and_quantity(ds: dict[str, Any], si_file: bool) -> tuple[str, str | None]:
    unit = str(ds.get("ordinate_axis_units_lab", "")).strip()
    label = str(ds.get("ordinate_axis_lab", "")).strip().casefold()
    quantity = label if label in QUANTITIES else AXIS_QUANTITY.get(ds["ordinate_spec_data_type"])
    if unit in _BLANK:
        # no label: the axis type's SI unit, unless dataset 164 declares another unit system
        unit = SI_UNIT_OF.get(quantity or "", "") if si_file else ""
        if not si_file:
            log.info("dataset %s: no unit label in a non-SI file; unit left empty", ds["id1"])
    return unit, quantity


def _channel(ds: dict[str, Any], name: str, where: str, path: Path, si_file: bool) -> Channel:
    values = np.asarray(ds["data"])
    _check_points(ds, values, where, path)
    fs_hz = snap_rate_hz(_increment_s(ds, values, where, path))
    unit, quantity = _unit_and_quantity(ds, si_file)
    t0 = float(ds.get("abscissa_min", 0.0))
    return make_channel(name, values.real, fs_hz, unit, quantity=quantity, t0_s=t0)


def _header_metadata(data: bytes, blocks: list[tuple[int, int]], kinds: list[int],
                     path: Path) -> dict[str, Any]:  # fmt: skip
    from pyuff.datasets.dataset_151 import _extract151
    from pyuff.datasets.dataset_164 import _extract164

    meta: dict[str, Any] = {"format": "uff58"}
    for (start, end), kind in zip(blocks, kinds, strict=True):
        if kind in (151, 164):
            text = data[start:end].decode("utf-8", errors="replace")
            parse = _extract151 if kind == 151 else _extract164
            ds = _parse(parse, text, f"dataset {kind} at byte {start}", path)
            meta[f"dataset_{kind}"] = {k: _jsonable(v) for k, v in ds.items() if k != "type"}
    return meta


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    return value if isinstance(value, (str, int, float, bool)) or value is None else str(value)


def read(path: Path, options: ReadOptions) -> Recording:
    """Read the time-response datasets 58/58b of a UFF file.

    Datasets of other function types (FRF, PSD, ...) and other dataset numbers are skipped
    (logged). ``options.channels`` limits which datasets are decoded.

    Raises
    ------
    CorruptFileError
        Unclosed dataset, point count not matching the header, unreadable dataset.
    AcquisitionError
        No time-response dataset in the file.
    """
    data = path.read_bytes()
    blocks = _blocks(data, path)
    kinds = [_kind(data, b) for b in blocks]
    where = {i: f"dataset {i} at byte {blocks[i][0]}" for i in range(len(blocks))}
    heads = {
        i: _dataset(data, blocks[i], binary, where[i], path, header_only=True)
        for i, (kind, binary) in enumerate(kinds)
        if kind == 58
    }
    wanted = [i for i, ds in heads.items() if int(ds["func_type"]) == FUNC_TIME_RESPONSE]
    if not wanted:
        funcs = sorted({int(ds["func_type"]) for ds in heads.values()})
        raise AcquisitionError(
            f"{path}: no time-response dataset 58 (dataset types "
            f"{sorted({k for k, _ in kinds})}, function types {funcs})"
        )
    names = dict(zip(wanted, _unique([_name(heads[i], i) for i in wanted]), strict=True))
    if options.channels is not None:
        wanted = [i for i in wanted if names[i] in options.channels]
    meta = _header_metadata(data, blocks, [k for k, _ in kinds], path)
    si_file = int(meta.get("dataset_164", {}).get("units_code", 1)) == 1
    channels = []
    for i in wanted:
        ds = _dataset(data, blocks[i], kinds[i][1], where[i], path, header_only=False)
        channels.append(_channel(ds, names[i], where[i], path, si_file))
    skipped = len(heads) - len(names)
    if skipped:
        log.info("%s: skipped %d dataset(s) 58 that are not time responses", path, skipped)
    meta["date"] = str(heads[wanted[0]].get("id3", "")) if wanted else ""
    return Recording(channels, source=str(path), metadata=meta)


def _dataset58(ch: Channel, index: int) -> dict[str, Any]:
    import pyuff

    n = ch.n_samples
    ds: dict[str, Any] = pyuff.prepare_58(
        binary=1,
        id1=ch.name,
        id2="epicycle",
        id3="NONE",
        id4="NONE",
        id5="NONE",
        func_type=FUNC_TIME_RESPONSE,
        rsp_ent_name=ch.name[:10].strip() or "NONE",
        rsp_node=index + 1,
        rsp_dir=0,
        ref_ent_name="NONE",
        ref_node=0,
        ref_dir=0,
        ord_data_type=4,
        num_pts=n,
        abscissa_spacing=1,
        abscissa_min=ch.t0_s,
        abscissa_inc=1.0 / ch.fs_hz,
        abscissa_spec_data_type=17,
        abscissa_axis_units_lab="s",
        ordinate_spec_data_type=QUANTITY_AXIS.get(ch.quantity, 1),
        ordinate_axis_units_lab=(ch.unit or "NONE")[:20],
        orddenom_spec_data_type=0,
        z_axis_spec_data_type=0,
        z_axis_value=0.0,
        data=np.array(ch.samples, dtype=np.float64),
        x=ch.t0_s + np.arange(n) / ch.fs_hz,
    )
    # prepare_58 has no parameters for the axis labels, _write58 reads them from the dict
    ds.update(abscissa_axis_lab="Time", ordinate_axis_lab=ch.quantity[:20])
    return ds


def _check_writable(rec: Recording, path: Path) -> None:
    for ch in rec.channels.values():
        if ch.n_samples < 2:
            raise AcquisitionError(f"{path}: channel {ch.name!r} has < 2 samples")
        if ch.gaps:
            raise AcquisitionError(f"{path}: UFF 58 cannot hold data gaps (channel {ch.name!r})")
        if len(ch.name) > 80 or "\n" in ch.name or "\r" in ch.name:
            raise AcquisitionError(f"{path}: channel name {ch.name!r} does not fit ID line 1")
        if len(ch.unit) > 20:
            raise AcquisitionError(f"{path}: unit {ch.unit!r} longer than 20 characters")


def write(recording: Recording, path: Path) -> None:
    """Write datasets 151, 164 (SI) and one binary 58b (float64) per channel.

    The increment is stored by pyuff as ``%13.5e`` (6 significant digits); :func:`read`
    snaps it back to the standard DAQ rate. The start time ``t0_s`` keeps 6 digits too.
    """
    import pyuff

    _check_writable(recording, path)
    path.unlink(missing_ok=True)
    uf = pyuff.UFF(str(path))
    header = pyuff.prepare_151(
        model_name=(Path(recording.source).name or "epicycle")[:80],
        description="epicycle recording",
        db_app="epicycle",
        program="epicycle",
    )
    units = pyuff.prepare_164(
        units_code=1,
        units_description="SI",
        temp_mode=2,
        length=1.0,
        force=1.0,
        temp=1.0,
        temp_offset=273.15,
    )
    sets = [header, units] + [_dataset58(ch, i) for i, ch in enumerate(recording.channels.values())]
    for ds in sets:
        _append(uf, ds, path)


def _append(uf: Any, ds: dict[str, Any], path: Path) -> None:
    # pyuff 2.5.8 _write58 reopens the file for the binary block and the closing "-1" line
    # and leaves that last handle to the garbage collector: silence its ResourceWarning and
    # collect at once so the line is flushed before the next append.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ResourceWarning)
        try:
            uf.write_sets(ds, mode="add")
        except Exception as err:  # pyuff raises bare Exception
            raise AcquisitionError(f"{path}: pyuff could not write dataset: {err}") from err
        finally:
            gc.collect()
