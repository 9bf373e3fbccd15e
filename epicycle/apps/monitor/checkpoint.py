"""Binary-safe checkpoint codec: JSON for the small state, one ``.npz`` blob for the arrays.

:meth:`StreamState.to_dict` writes raw samples as JSON lists — exact, but ~1 s per window
for several channels of buffered samples. The checkpoint keeps the same fields, with the
sample arrays moved into an ``.npz`` (``numpy.savez``; loaded with ``allow_pickle=False``, so
no user data is ever unpickled). float64 bytes round-trip exactly, so a resumed run computes
the same rows (tested).
"""

from __future__ import annotations

import io
from dataclasses import replace
from typing import Any

import numpy as np

from epicycle.pipeline.streaming import ChannelBuffer, StreamState


def pack_arrays(arrays: dict[str, np.ndarray]) -> bytes:
    """Arrays → ``.npz`` bytes."""
    buf = io.BytesIO()
    np.savez(buf, allow_pickle=False, **arrays)
    return buf.getvalue()


def unpack_arrays(blob: bytes) -> dict[str, np.ndarray]:
    """``.npz`` bytes → arrays (no pickles)."""
    if not blob:
        return {}
    with np.load(io.BytesIO(blob), allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def stream_state_parts(
    st: StreamState, prefix: str = "stream"
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Split a :class:`StreamState` into its JSON part and its arrays."""
    light = replace(st, buffers={}, angle_samples=np.zeros(0), angle_times=np.zeros(0))
    doc = light.to_dict()
    doc["buffers"] = {
        k: {
            "name": b.name,
            "fs_hz": b.fs_hz,
            "quantity": b.quantity,
            "unit": b.unit,
            "origin_s": b.origin_s,
            "start_index": b.start_index,
        }
        for k, b in st.buffers.items()
    }
    arrays = {f"{prefix}/buf/{k}": b.samples for k, b in st.buffers.items()}
    arrays[f"{prefix}/angle_samples"] = st.angle_samples
    arrays[f"{prefix}/angle_times"] = st.angle_times
    return doc, arrays


def stream_state_from(
    doc: dict[str, Any], arrays: dict[str, np.ndarray], prefix: str = "stream"
) -> StreamState:
    """Inverse of :func:`stream_state_parts`."""
    d = dict(doc)
    metas = d.pop("buffers")
    d.update(buffers={}, angle_samples=[], angle_times=[])
    st = StreamState.from_dict(d)
    st.buffers = {
        k: ChannelBuffer(
            m["name"],
            m["fs_hz"],
            m["quantity"],
            m["unit"],
            m["origin_s"],
            int(m["start_index"]),
            np.asarray(arrays[f"{prefix}/buf/{k}"], dtype=np.float64),
        )
        for k, m in metas.items()
    }
    st.angle_samples = np.asarray(arrays[f"{prefix}/angle_samples"], dtype=np.float64)
    st.angle_times = np.asarray(arrays[f"{prefix}/angle_times"], dtype=np.float64)
    return st
