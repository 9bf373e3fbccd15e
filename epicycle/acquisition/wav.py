"""WAV recordings (RIFF/WAVE, Microsoft & IBM 1991; IEEE-float format tag 3), via scipy.io.

Scale:

* **float** (32/64-bit) samples are values in the channel's SI unit. Files written here are
  float32 and carry a JSON description (channel names, SI units, quantities, exact rate and
  start) in a ``LIST``/``INFO``/``ICMT`` chunk, which other players ignore.
* **PCM** integer samples are read as fractions of full scale, x / 2^(bits−1) in [−1, 1)
  (8-bit: (x − 128)/128), unit ``""`` (quantity ``"other"``) unless the JSON chunk names
  a unit. Channels without a description are named ``ch0``, ``ch1``, ...

Writing needs channels of equal rate, length and start; float32 keeps ~7 significant digits.
"""

from __future__ import annotations

import io
import json
import struct
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from epicycle.acquisition.base import MAX_CHANNELS, ReadOptions
from epicycle.acquisition.units import make_channel
from epicycle.core import Recording
from epicycle.errors import AcquisitionError, CorruptFileError

MAGIC = "epicycle-wav-1"


def sniff(head: bytes) -> bool:
    """True for a RIFF/WAVE file."""
    return head[:4] == b"RIFF" and head[8:12] == b"WAVE"


def _chunks(data: bytes, path: Path) -> dict[bytes, bytes]:
    """Top-level RIFF chunks by id (the first of each), with a bounds check on every size."""
    if not sniff(data[:12]):
        raise CorruptFileError(str(path), 0, "not a RIFF/WAVE file")
    out: dict[bytes, bytes] = {}
    pos = 12
    while pos + 8 <= len(data):
        cid, size = data[pos : pos + 4], struct.unpack("<I", data[pos + 4 : pos + 8])[0]
        if pos + 8 + size > len(data):
            raise CorruptFileError(str(path), pos, f"chunk {cid!r} of {size} bytes runs past EOF")
        out.setdefault(cid, data[pos + 8 : pos + 8 + size])
        pos += 8 + size + (size & 1)
    return out


def _description(chunks: dict[bytes, bytes], path: Path) -> dict[str, Any] | None:
    body = chunks.get(b"LIST", b"")
    if body[:4] != b"INFO":
        return None
    pos = 4
    while pos + 8 <= len(body):
        cid, size = body[pos : pos + 4], struct.unpack("<I", body[pos + 4 : pos + 8])[0]
        if cid == b"ICMT":
            text = body[pos + 8 : pos + 8 + size].rstrip(b"\x00").decode("utf-8", "replace")
            try:
                desc = json.loads(text)
            except json.JSONDecodeError:
                return None
            return desc if isinstance(desc, dict) and desc.get("format") == MAGIC else None
        pos += 8 + size + (size & 1)
    return None


def _full_scale(data: np.ndarray) -> np.ndarray:
    with np.errstate(all="ignore"):  # non-finite float samples are refused by make_channel
        return _to_float(data)


def _to_float(data: np.ndarray) -> np.ndarray:
    if data.dtype == np.uint8:
        return (data.astype(np.float64) - 128.0) / 128.0
    if np.issubdtype(data.dtype, np.integer):
        return data.astype(np.float64) / float(2 ** (8 * data.dtype.itemsize - 1))
    return data.astype(np.float64)


def read(path: Path, options: ReadOptions) -> Recording:
    """Read a WAV file (see the module docstring for the scale).

    Raises
    ------
    CorruptFileError
        Bad RIFF structure or a chunk that runs past the end of the file.
    """
    from scipy.io import wavfile

    raw = path.read_bytes()
    chunks = _chunks(raw, path)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # unknown chunks are skipped either way
            rate, data = wavfile.read(io.BytesIO(raw))
    except (ValueError, struct.error, EOFError) as err:
        raise CorruptFileError(str(path), None, f"scipy cannot read the WAVE data: {err}") from err
    values = _full_scale(np.asarray(data))
    values = values[:, None] if values.ndim == 1 else values
    if values.shape[1] > MAX_CHANNELS or rate <= 0:
        raise CorruptFileError(str(path), "fmt", f"{values.shape[1]} channels at {rate} Hz")
    desc = _description(chunks, path)
    return _recording(values, float(rate), desc, path)


def _recording(
    values: np.ndarray, rate: float, desc: dict[str, Any] | None, path: Path
) -> Recording:
    n = values.shape[1]
    specs: list[dict[str, Any]] = [{"name": f"ch{k}"} for k in range(n)]
    fs_hz, t0 = rate, 0.0
    if desc is not None and len(desc.get("channels", [])) == n:
        specs = desc["channels"]
        fs_hz = float(desc.get("fs_hz", rate))
        t0 = float(desc.get("t0_s", 0.0))
    channels = [
        make_channel(
            str(spec["name"]),
            values[:, k],
            fs_hz,
            str(spec.get("unit", "")),
            quantity=spec.get("quantity"),
            t0_s=t0,
        )
        for k, spec in enumerate(specs)
    ]
    return Recording(channels, source=str(path), metadata={"format": "wav"})


def _info_chunk(text: str) -> bytes:
    body = text.encode("utf-8") + b"\x00"
    if len(body) & 1:
        body += b"\x00"
    icmt = b"ICMT" + struct.pack("<I", len(body)) + body
    payload = b"INFO" + icmt
    return b"LIST" + struct.pack("<I", len(payload)) + payload


def write(recording: Recording, path: Path) -> None:
    """Write a float32 WAV with the JSON description chunk (equal rates and lengths only)."""
    from scipy.io import wavfile

    chans = list(recording.channels.values())
    if not chans:
        raise AcquisitionError(f"{path}: the recording has no channels")
    if len({(c.fs_hz, c.n_samples, c.t0_s) for c in chans}) != 1:
        raise AcquisitionError(f"{path}: WAV needs channels of equal rate, length and start")
    desc = {
        "format": MAGIC,
        "fs_hz": chans[0].fs_hz,
        "t0_s": chans[0].t0_s,
        "channels": [{"name": c.name, "unit": c.unit, "quantity": c.quantity} for c in chans],
    }
    buf = io.BytesIO()
    data = np.column_stack([c.samples for c in chans]).astype(np.float32)
    wavfile.write(buf, max(1, round(chans[0].fs_hz)), data)
    riff = buf.getvalue()
    extra = _info_chunk(json.dumps(desc))
    # insert the LIST chunk after "fmt " (before "data") and fix the RIFF size
    data_at = riff.find(b"data", 12)
    out = riff[:data_at] + extra + riff[data_at:]
    path.write_bytes(out[:4] + struct.pack("<I", len(out) - 8) + out[8:])
