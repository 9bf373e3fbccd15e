"""Parquet recordings (Apache Parquet format spec), read and written with pyarrow.

Written files hold a ``time_s`` column and one float64 column per channel (named exactly as
the channel), plus a JSON description in the schema metadata key ``epicycle`` (units,
quantities, exact rate and start time), so they round-trip exactly. Other Parquet tables
are read like CSV: a time column (``ReadOptions.time_column`` or ``time``/``time_s``/``t``)
or ``ReadOptions.fs_hz``; units from ``name [unit]`` column names. Gaps are NaN (nulls).
"""

from __future__ import annotations

import datetime as dt
import json
from pathlib import Path
from typing import Any

from epicycle.acquisition.base import MAX_CHANNELS, MAX_SAMPLES_PER_CHANNEL, ReadOptions
from epicycle.acquisition.csv_io import frame_to_recording, table_of
from epicycle.acquisition.units import SI_UNIT_OF
from epicycle.core import Recording
from epicycle.errors import CorruptFileError

META_KEY = b"epicycle"
MAGIC = "epicycle-parquet-1"


def sniff(head: bytes) -> bool:
    """True for a Parquet file (``PAR1`` magic)."""
    return head[:4] == b"PAR1"


def _description(schema_meta: dict[bytes, bytes] | None) -> dict[str, Any] | None:
    if not schema_meta or META_KEY not in schema_meta:
        return None
    try:
        desc = json.loads(schema_meta[META_KEY])
    except (json.JSONDecodeError, UnicodeDecodeError):
        return None
    return desc if isinstance(desc, dict) and desc.get("format") == MAGIC else None


def _check_footer(meta: Any, path: Path) -> None:
    """Rows and columns the footer announces must fit the channel/sample caps.

    pyarrow allocates the whole table from these counts before any value is checked.
    """
    if not 0 < meta.num_columns <= MAX_CHANNELS + 1:
        raise CorruptFileError(str(path), "footer", f"{meta.num_columns} columns announced")
    if not 0 <= meta.num_rows <= MAX_SAMPLES_PER_CHANNEL:
        raise CorruptFileError(str(path), "footer", f"{meta.num_rows} rows announced")


def read(path: Path, options: ReadOptions) -> Recording:
    """Read a Parquet table as a recording.

    Raises
    ------
    CorruptFileError
        pyarrow cannot read the file.
    AcquisitionError
        No time column and no ``fs_hz``, or a non-uniform time column.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        _check_footer(pq.read_metadata(path), path)
        table = pq.read_table(path)
    except (pa.ArrowException, OSError) as err:
        raise CorruptFileError(str(path), None, f"not a readable Parquet file: {err}") from err
    desc = _description(table.schema.metadata)
    frame = table.to_pandas()
    if desc is None:
        return frame_to_recording(frame, path, options, fmt="parquet")
    units = {c["name"]: c.get("unit", "") for c in desc.get("channels", [])}
    opts = ReadOptions(time_column="time_s", fs_hz=options.fs_hz)
    rec = frame_to_recording(frame, path, opts, units=units, fmt="parquet")
    return _apply_description(rec, desc)


def _apply_description(rec: Recording, desc: dict[str, Any]) -> Recording:
    specs = {c["name"]: c for c in desc.get("channels", [])}
    fs_hz = float(desc["fs_hz"])
    t0 = float(desc.get("t0_s", 0.0))
    chans = []
    for ch in rec.channels.values():
        stated = specs.get(ch.name, {}).get("quantity")
        quantity = stated if SI_UNIT_OF.get(stated or "") == ch.unit else ch.quantity
        chans.append(ch.with_samples(ch.samples, fs_hz=fs_hz, t0_s=t0, quantity=quantity))
    start = desc.get("start_time") or None
    return Recording(
        chans,
        start_time=dt.datetime.fromisoformat(start) if start else None,
        source=rec.source,
        metadata={"format": "parquet", **desc.get("metadata", {})},
    )


def write(recording: Recording, path: Path) -> None:
    """Write a Parquet table with the ``epicycle`` schema description (equal rates only)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    frame = table_of(recording, path)
    chans = list(recording.channels.values())
    desc = {
        "format": MAGIC,
        "fs_hz": chans[0].fs_hz,
        "t0_s": chans[0].t0_s,
        "start_time": recording.start_time.isoformat() if recording.start_time else "",
        "channels": [{"name": c.name, "unit": c.unit, "quantity": c.quantity} for c in chans],
        "metadata": json.loads(json.dumps(dict(recording.metadata), default=str)),
    }
    table = pa.Table.from_pandas(frame, preserve_index=False)
    meta = dict(table.schema.metadata or {})
    meta[META_KEY] = json.dumps(desc).encode()
    pq.write_table(table.replace_schema_metadata(meta), path)
