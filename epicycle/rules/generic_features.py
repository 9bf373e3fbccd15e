"""Kinematics-free window descriptors for generic mode (unknown geometry, tacho or fs).

Per accelerometer channel and per window of ``window_samples`` samples:

* statistics: RMS, crest factor, kurtosis, skewness (ISO 13373-3 time-domain descriptors);
* spectral shape of the Welch PSD (Welch 1967): centroid, spread, entropy and flatness
  (Wiener entropy) — Peeters 2004, "A large set of audio features", IRCAM — with frequency
  as a fraction of Nyquist so that no sample rate is needed;
* band energies: the PSD's share in ``n_bands`` equal-width bands, dB;
* ``spec_dist``: the log-spectral distance (RMS difference of 10·log10 PSD, dB; Gray & Markel
  1976) to the commissioned reference spectrum of the channel — the "spectral distance to
  the commissioned baseline" of CM practice, sensitive to any change of the spectrum's shape
  (new sidebands, shifted resonances) whatever the kinematics.

Columns are named ``<descriptor>__<channel>`` so that the component naming rule
(:func:`epicycle.rules.ruleset.component_of`) never mistakes them for sun/planet/ring evidence.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy import signal

from epicycle.config import GearboxConfig
from epicycle.core import Channel, Recording

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class GenericSettings:
    """Window and spectrum sizes (samples)."""

    window_samples: int = 4096
    nperseg: int = 512
    n_bands: int = 8

    def __post_init__(self) -> None:
        if self.nperseg < 16 or self.window_samples < 2 * self.nperseg:
            raise ValueError(
                f"generic settings: need nperseg ≥ 16 and window_samples ≥ 2·nperseg, got "
                f"{self.window_samples}, {self.nperseg}"
            )
        if self.n_bands < 1 or self.n_bands > self.nperseg // 4:
            raise ValueError(f"generic settings: n_bands {self.n_bands} out of range")

    def to_dict(self) -> dict[str, int]:
        """JSON-able form (stored in the baseline's ``extractor``)."""
        return asdict(self)


def window_starts(valid: NDArray[np.bool_], window: int) -> list[int]:
    """Start indices of whole, gap-free, non-overlapping windows of a validity mask."""
    edges = np.flatnonzero(np.diff(np.concatenate(([0], valid.astype(np.int8), [0]))))
    out: list[int] = []
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        out.extend(range(int(a), int(b) - window + 1, window))
    return out


def _common_valid(rec: Recording, names: Sequence[str]) -> NDArray[np.bool_]:
    chans = [rec[n] for n in names]
    if len({(c.fs_hz, c.n_samples, c.t0_s) for c in chans}) > 1:
        raise ValueError(
            f"{rec.source or 'recording'}: generic descriptors need the sensor channels "
            f"{list(names)} on one clock (same rate, length and start)"
        )
    valid = np.ones(chans[0].n_samples, dtype=bool)
    for c in chans:
        valid &= c.valid_mask()
    return valid


def window_log_psd(x: FloatArray, nperseg: int) -> FloatArray:
    """10·log10 Welch PSD (Hann, 50 % overlap) of one window, per sample² (fs = 1)."""
    _, p = signal.welch(x, fs=1.0, nperseg=nperseg, detrend="constant")
    return np.asarray(10.0 * np.log10(np.maximum(p, 1e-30)), dtype=np.float64)


def _spectral_shape(log_psd: FloatArray, n_bands: int) -> dict[str, float]:
    p = 10.0 ** (log_psd / 10.0)
    f = np.linspace(0.0, 1.0, p.size)
    w = p / p.sum()
    centroid = float(np.sum(f * w))
    out = {
        "centroid": centroid,
        "spread": float(np.sqrt(np.sum((f - centroid) ** 2 * w))),
        "entropy": float(-np.sum(w * np.log(w + 1e-300)) / np.log(p.size)),
        "flatness": float(np.exp(np.mean(np.log(p + 1e-300))) / np.mean(p)),
    }
    for i, band in enumerate(np.array_split(w[1:], n_bands)):
        out[f"band{i}_db"] = float(10.0 * np.log10(band.sum() + 1e-300))
    return out


def _statistics(x: FloatArray) -> dict[str, float]:
    rms = float(np.sqrt(np.mean(x * x)))
    d = x - x.mean()
    m2 = float(np.mean(d * d))
    # biased moment estimators, as scipy.stats.kurtosis(fisher=False) / skew
    m3, m4 = float(np.mean(d**3)), float(np.mean(d**4))
    return {
        "rms": rms,
        "crest": float(np.max(np.abs(x)) / rms) if rms > 0 else 0.0,
        "kurtosis": m4 / m2**2 if m2 > 0 else 0.0,
        "skewness": m3 / m2**1.5 if m2 > 0 else 0.0,
    }


def channel_windows(
    ch: Channel, settings: GenericSettings, starts: Sequence[int]
) -> tuple[list[dict[str, float]], FloatArray]:
    """Descriptors and log-PSDs (windows × bins) of one channel at the given window starts."""
    rows, spectra = [], []
    for a in starts:
        x = ch.samples[a : a + settings.window_samples]
        lp = window_log_psd(x, settings.nperseg)
        rows.append({**_statistics(x), **_spectral_shape(lp, settings.n_bands)})
        spectra.append(lp)
    width = settings.nperseg // 2 + 1
    return rows, np.array(spectra).reshape(-1, width)


def log_spectral_distance(spectra: FloatArray, reference: FloatArray) -> FloatArray:
    """RMS difference of log-spectra, dB (Gray & Markel 1976), per row of ``spectra``."""
    ref = np.asarray(reference, dtype=np.float64)
    if spectra.shape[-1] != ref.shape[-1]:
        raise ValueError(
            f"spectral distance: {spectra.shape[-1]} bins against a {ref.shape[-1]}-bin reference "
            "(different nperseg?)"
        )
    return np.asarray(np.sqrt(np.mean((spectra - ref) ** 2, axis=-1)), dtype=np.float64)


def accelerometers(rec: Recording, cfg: GearboxConfig) -> list[str]:
    """Configured sensor channels present in the recording."""
    return [s.channel for s in cfg.sensors if s.channel in rec]


def generic_indicators(
    rec: Recording,
    cfg: GearboxConfig,
    *,
    settings: GenericSettings | None = None,
    reference: Mapping[str, Sequence[float]] | None = None,
) -> pd.DataFrame:
    """One row per window: descriptors of every configured channel (``<name>__<channel>``).

    Windows are common to all sensor channels (gap-free in every one); ``spec_dist__<ch>``
    is present when a reference spectrum of that channel is given.
    """
    st = settings or GenericSettings()
    table, spectra = _table_and_spectra(rec, cfg, st)
    if reference:
        for name, sp in spectra.items():
            if name in reference:
                table[f"spec_dist__{name}"] = log_spectral_distance(sp, np.asarray(reference[name]))
    return table


def _table_and_spectra(
    rec: Recording, cfg: GearboxConfig, st: GenericSettings
) -> tuple[pd.DataFrame, dict[str, FloatArray]]:
    names = accelerometers(rec, cfg)
    if not names:
        raise ValueError(f"{rec.source or 'recording'}: none of the configured sensors is present")
    starts = window_starts(_common_valid(rec, names), st.window_samples)
    columns: dict[str, list[float]] = {}
    spectra: dict[str, FloatArray] = {}
    for name in names:
        rows, spectra[name] = channel_windows(rec[name], st, starts)
        for row in rows:
            for key, value in row.items():
                columns.setdefault(f"{key}__{name}", []).append(value)
    table = pd.DataFrame(columns, index=pd.RangeIndex(len(starts)))
    first = rec[names[0]]
    t0 = first.t0_s + np.asarray(starts, dtype=float) / first.fs_hz
    table.insert(0, "t_start_s", t0)
    table.insert(1, "t_end_s", t0 + st.window_samples / first.fs_hz)
    return table, spectra


def window_spectra(
    rec: Recording, cfg: GearboxConfig, settings: GenericSettings | None = None
) -> dict[str, FloatArray]:
    """Log-PSD of every window (rows) per configured channel."""
    return _table_and_spectra(rec, cfg, settings or GenericSettings())[1]


def commissioning_table(
    recordings: Sequence[Recording], cfg: GearboxConfig, settings: GenericSettings | None = None
) -> tuple[pd.DataFrame, dict[str, list[float]]]:
    """Descriptor table of healthy recordings and the reference spectra learnt from them.

    The training windows' ``spec_dist`` are measured *out of sample*: against the reference
    of the other recordings (leave-one-recording-out), or of the other windows when a single
    recording is given (jackknife), so that their spread is what a new healthy recording shows
    and the limits are not biased low.
    """
    st = settings or GenericSettings()
    parts = [_table_and_spectra(r, cfg, st) for r in recordings]
    if not parts:
        raise ValueError("commissioning needs at least one recording")
    reference: dict[str, list[float]] = {}
    for name in parts[0][1]:
        per_rec = [sp[name] for _, sp in parts if name in sp and len(sp[name])]
        means = np.array([s.mean(axis=0) for s in per_rec])
        reference[name] = means.mean(axis=0).tolist()
        for (table, sp), loo in zip(parts, _leave_one_out(per_rec, means), strict=True):
            table[f"spec_dist__{name}"] = log_spectral_distance(sp[name], loo)
    tables = [t.assign(recording=i) for i, (t, _) in enumerate(parts)]
    return pd.concat(tables, ignore_index=True), reference


def _leave_one_out(per_rec: Sequence[FloatArray], means: FloatArray) -> list[FloatArray]:
    if len(per_rec) == 1:
        s = per_rec[0]
        n = s.shape[0]
        return [(n * means[0] - s) / max(n - 1, 1)]
    total = means.sum(axis=0)
    return [(total - m) / (len(means) - 1) for m in means]
