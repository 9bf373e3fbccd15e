"""The one registry of file formats and stream schemes, and the public ``read``/``write``.

Adding a file format = one adapter module + one :class:`~epicycle.acquisition.base.FileFormat`
line in :data:`FORMATS`. Adapters are imported lazily, so a missing optional dependency only
matters when that format is used, and then raises
:class:`~epicycle.errors.MissingDependencyError` naming the extra to install (the xarray
backend habit). Where suffixes are shared (``.mat`` v5 vs v7.3/HDF5) the first bytes of the
file are offered to each candidate's ``sniff`` in table order (the ObsPy plugin habit);
sniffers see a bytes copy, so they cannot move any file position.

After the adapter has read the raw file, :func:`read` applies what is common to all formats:
channel selection, time range, and the configuration (tacho and accelerometer channels by
name, accelerometer sensitivity, sensor metadata).
"""

from __future__ import annotations

import functools
import importlib
import importlib.util
import logging
from dataclasses import dataclass, replace
from pathlib import Path
from types import ModuleType
from urllib.parse import urlsplit

from epicycle.acquisition.base import MAX_CHANNELS, FileFormat, ReadOptions, Source, suffix_of
from epicycle.acquisition.isolate import isolation_available, read_isolated
from epicycle.acquisition.library_log import routed_library_logs
from epicycle.acquisition.units import volts_to_acceleration
from epicycle.config import GearboxConfig, SensorSection
from epicycle.core import Channel, Recording, SensorInfo, sensitivity_v_per_m_s2
from epicycle.errors import (
    AcquisitionError,
    ConfigError,
    CorruptFileError,
    EpicycleError,
    MissingDependencyError,
    UnknownFormatError,
)

log = logging.getLogger(__name__)

_PKG = "epicycle.acquisition"

#: Every file format, in sniffing preference order (first match wins where suffixes clash).
FORMATS: tuple[FileFormat, ...] = (
    FileFormat("uff58", (".uff", ".unv"), f"{_PKG}.uff", requires=("pyuff",), writable=True),
    FileFormat(
        "mat-v7.3", (".mat",), f"{_PKG}.hdf5", requires=("h5py",), sniffable=True, isolate=True
    ),
    FileFormat(
        "mat-v5", (".mat",), f"{_PKG}.matlab", requires=("scipy",), writable=True, sniffable=True
    ),
    FileFormat("csv", (".csv", ".csv.gz"), f"{_PKG}.csv_io", requires=("pandas",), writable=True),
    FileFormat("wav", (".wav",), f"{_PKG}.wav", requires=("scipy",), writable=True),
    FileFormat(
        "hdf5", (".h5", ".hdf5"), f"{_PKG}.hdf5", requires=("h5py",), writable=True, isolate=True
    ),
    FileFormat(
        "parquet", (".parquet", ".pq"), f"{_PKG}.parquet_io", requires=("pyarrow",), writable=True
    ),
    FileFormat("tdms", (".tdms",), f"{_PKG}.tdms", requires=("nptdms",)),
    FileFormat("mdf4", (".mf4", ".mdf"), f"{_PKG}.mdf4", requires=("asammdf",), isolate=True),
    FileFormat(
        "can-log",
        (".blf", ".asc", ".asc.gz", ".trc", ".log"),
        f"{_PKG}.can_log",
        extra="can",
        requires=("can", "cantools"),
        writable=True,
    ),
    FileFormat(
        "mcap", (".mcap",), f"{_PKG}.mcap_io", requires=("mcap", "google.protobuf"), writable=True
    ),
)

#: Bytes offered to sniffers (MATLAB v7.3 puts the HDF5 signature after a 512-byte userblock).
SNIFF_BYTES = 1024


@dataclass(frozen=True)
class StreamScheme:
    """One stream-scheme line: ``<scheme>://...`` opens with ``module.function(uri, config)``."""

    scheme: str
    module: str
    function: str
    extra: str = "files"
    requires: tuple[str, ...] = ()


STREAMS: tuple[StreamScheme, ...] = (
    StreamScheme("can", f"{_PKG}.streams", "open_can", extra="can", requires=("can", "cantools")),
    StreamScheme("replay", f"{_PKG}.streams", "open_replay"),
    StreamScheme("mcap", f"{_PKG}.streams", "open_mcap", requires=("mcap", "google.protobuf")),
)


def formats() -> tuple[FileFormat, ...]:
    """Every registered file format, in sniffing order."""
    return FORMATS


def _all_suffixes() -> list[str]:
    return sorted({s for f in FORMATS for s in f.suffixes})


def _candidates(path: Path, *, writable: bool) -> list[FileFormat]:
    suffix = suffix_of(path, tuple(_all_suffixes()))
    found = [f for f in FORMATS if suffix in f.suffixes and (f.writable or not writable)]
    if suffix is None or not found:
        what = "written" if writable else "read"
        choices = sorted({s for f in FORMATS if f.writable or not writable for s in f.suffixes})
        raise UnknownFormatError(
            f"{path}: no format can be {what} for this file name; known suffixes: {choices}"
        )
    return found


def _has_package(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


def _import_adapter(module: str, extra: str, requires: tuple[str, ...], what: str) -> ModuleType:
    for package in requires:
        if not _has_package(package):
            raise MissingDependencyError(package, extra, what)
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as err:
        if err.name is not None and not err.name.startswith("epicycle"):
            raise MissingDependencyError(err.name, extra, what) from err
        raise UnknownFormatError(f"{what}: the adapter module {module} is not available") from err


def adapter(fmt: FileFormat) -> ModuleType:
    """Import the adapter module of ``fmt`` (raises MissingDependencyError naming the extra)."""
    return _import_adapter(fmt.module, fmt.extra, fmt.requires, f"{fmt.name} files")


def _read_head(path: Path) -> bytes:
    try:
        with path.open("rb") as fh:
            return fh.read(SNIFF_BYTES)
    except OSError as err:
        raise AcquisitionError(f"{path}: cannot open ({err.strerror or err})") from err


def detect_format(path: str | Path) -> FileFormat:
    """The format that reads ``path``: by suffix, then by magic bytes where suffixes clash.

    Raises
    ------
    UnknownFormatError
        No format claims the suffix.
    CorruptFileError
        Several formats claim the suffix and none recognises the file's first bytes.
    """
    p = Path(path)
    found = _candidates(p, writable=False)
    if len(found) == 1:
        return found[0]
    head = _read_head(p)
    for fmt in found:
        # adapters import their libraries inside functions, so sniffing needs none of them
        if fmt.sniffable and _import_adapter(fmt.module, fmt.extra, (), fmt.name).sniff(head):
            return fmt
    names = ", ".join(f.name for f in found)
    raise CorruptFileError(str(p), 0, f"first bytes match none of the formats {names}")


def _merged_options(options: ReadOptions | None, config: GearboxConfig | None) -> ReadOptions:
    opts = options or ReadOptions()
    if config is None:
        return opts
    rec = config.recording
    if opts.fs_hz is None and rec.fs_hz is not None:
        opts = replace(opts, fs_hz=rec.fs_hz)
    if opts.time_column is None and rec.time_column is not None:
        opts = replace(opts, time_column=rec.time_column)
    return opts


def _call_reader(fmt: FileFormat, path: Path, options: ReadOptions) -> Recording:
    module = adapter(fmt)
    for package in fmt.requires:
        # imported before the routing starts, so that the loggers a library creates (and
        # the console handlers it attaches) at import are routed too
        importlib.import_module(package)
    try:
        # asammdf prints channel dumps to stdout on bad blocks: keep them off the terminal
        stdout = fmt.name == "mdf4"
        with routed_library_logs(logging.getLogger(fmt.module), capture_stdout=stdout):
            if fmt.isolate and isolation_available():
                rec = read_isolated(
                    functools.partial(module.read, path, options), path, fmt.requires[0]
                )
            else:
                rec = module.read(path, options)
    except EpicycleError:
        raise
    except (MemoryError, RecursionError) as err:
        raise CorruptFileError(str(path), None, f"{fmt.name}: {type(err).__name__}") from err
    except Exception as err:  # a library choking on bad bytes: never let it escape raw
        raise CorruptFileError(
            str(path), None, f"{fmt.name} reader failed: {type(err).__name__}: {err}"
        ) from err
    if not isinstance(rec, Recording):
        raise AcquisitionError(f"{path}: {fmt.module}.read returned {type(rec).__name__}")
    return rec


def read(
    path: str | Path,
    *,
    config: GearboxConfig | None = None,
    options: ReadOptions | None = None,
) -> Recording:
    """Read a recording file of any registered format.

    Parameters
    ----------
    path : str or Path
        The file; its format comes from the suffix (longest first, e.g. ``.csv.gz``), and
        from its first bytes where suffixes are shared (``.mat``).
    config : GearboxConfig, optional
        Names the tacho and accelerometer channels (``[tacho] channel``,
        ``[[sensors]] channel``; each must exist), gives sensitivities for channels recorded
        in volts and ``[recording] fs_hz``/``time_column`` for files that carry none.
    options : ReadOptions, optional
        Explicit reader options; they take precedence over the config.

    Returns
    -------
    Recording
        Channels in SI units with names kept; ``source`` is the path; ``history`` records
        the read.

    Raises
    ------
    UnknownFormatError, MissingDependencyError, CorruptFileError, AcquisitionError,
    ConfigError
        See :mod:`epicycle.errors`; a corrupt file never returns partial data.
    """
    p = Path(path)
    if not p.is_file():
        raise AcquisitionError(f"{p}: no such file")
    fmt = detect_format(p)
    opts = _merged_options(options, config)
    rec = _call_reader(fmt, p, opts)
    if config is not None and fmt.name == "can-log":
        # DAQ frames carry no names: channels come back as the DBC names them (acc0, tacho)
        from epicycle.acquisition.can_decoder import rename_for_config

        rec = rename_for_config(rec, config)
    rec = _postprocess(rec, p, opts, config)
    return rec.with_history(f"read {fmt.name} {p}")


def _postprocess(
    rec: Recording, path: Path, opts: ReadOptions, config: GearboxConfig | None
) -> Recording:
    if not rec.channels:
        raise AcquisitionError(f"{path}: the file holds no time-history channel")
    if len(rec.channels) > MAX_CHANNELS:
        raise CorruptFileError(str(path), None, f"{len(rec.channels)} channels > {MAX_CHANNELS}")
    rec = Recording(rec.channels, rec.start_time, str(path), rec.metadata, rec.history)
    if opts.channels is not None:
        _require(rec, opts.channels, "options.channels", path)
        rec = rec.select(list(opts.channels))
    if opts.start_s is not None or opts.end_s is not None:
        start = opts.start_s if opts.start_s is not None else -float("inf")
        end = opts.end_s if opts.end_s is not None else float("inf")
        rec = rec.slice_time(start, end)
    if config is not None:
        rec = apply_config(rec, config)
    return rec


def _require(rec: Recording, names: tuple[str, ...] | list[str], key: str, path: Path) -> None:
    missing = [n for n in names if n not in rec.channels]
    if missing:
        raise ConfigError(
            key, f"{path}: no channel {missing[0]!r}; the file has {rec.channel_names}"
        )


def apply_config(rec: Recording, config: GearboxConfig) -> Recording:
    """Tag the configured tacho and accelerometer channels (names must exist in ``rec``).

    Accelerometer channels recorded in volts are converted with ``sensitivity_mv_per_g``;
    sensor metadata (location, direction, ring angle, sensitivity) is attached.

    Raises
    ------
    ConfigError
        A configured channel is missing (the message lists the file's channels), or an
        accelerometer channel is in volts without a sensitivity, or in a unit that is not
        an acceleration.
    """
    changed: list[Channel] = []
    path = Path(rec.source)
    if config.tacho is not None:
        _require(rec, [config.tacho.channel], "tacho.channel", path)
        changed.append(_tacho_channel(rec[config.tacho.channel], path))
    for i, sensor in enumerate(config.sensors):
        key = f"sensors.{i}"
        _require(rec, [sensor.channel], f"{key}.channel", path)
        changed.append(_sensor_channel(rec[sensor.channel], sensor, key, path))
    return rec.with_channels(changed)


def _tacho_channel(ch: Channel, path: Path) -> Channel:
    # a tacho may come as the analog pulse train (V) or as a speed channel (rpm): keep speed
    if ch.quantity in ("speed", "tacho"):
        return ch
    if ch.unit not in ("V", ""):
        raise ConfigError(
            "tacho.channel",
            f"{path}: channel {ch.name!r} holds {ch.quantity} in {ch.unit!r}, not a tacho "
            "pulse signal (V) or a speed (rpm)",
        )
    return ch.with_samples(ch.samples, quantity="tacho", unit="V")


def _sensor_channel(ch: Channel, sensor: SensorSection, key: str, path: Path) -> Channel:
    if ch.unit == "V" and ch.quantity in ("voltage", "acceleration", "other"):
        if sensor.sensitivity_mv_per_g is None:
            raise ConfigError(
                f"{key}.sensitivity_mv_per_g",
                f"{path}: channel {ch.name!r} is in volts; give the sensitivity to convert it",
            )
        ch = volts_to_acceleration(ch, sensor.sensitivity_mv_per_g)
    elif ch.quantity == "other" and ch.unit == "":
        log.info("%s: channel %r has no unit; taken as acceleration in m/s^2", path, ch.name)
        ch = ch.with_samples(ch.samples, quantity="acceleration", unit="m/s^2")
    elif ch.quantity != "acceleration":
        raise ConfigError(
            f"{key}.channel",
            f"{path}: channel {ch.name!r} holds {ch.quantity} in {ch.unit!r}, not acceleration",
        )
    base = ch.sensor or SensorInfo()
    configured = (
        sensitivity_v_per_m_s2(sensor.sensitivity_mv_per_g)
        if sensor.sensitivity_mv_per_g is not None
        else None
    )
    info = SensorInfo(
        location=sensor.location,
        direction=sensor.direction,
        angle_deg=sensor.angle_deg,
        sensitivity_v_per_unit=base.sensitivity_v_per_unit or configured,
    )
    return ch.with_samples(ch.samples, sensor=info)


def write(recording: Recording, path: str | Path) -> None:
    """Write ``recording`` in the format given by the suffix of ``path``.

    Writable: ``.uff`` (UFF 58b), ``.mat`` (MATLAB v5, Testlab layout), ``.csv``, ``.wav``,
    ``.h5``, ``.parquet``, and, when their adapters are installed, ``.mcap``, ``.blf``,
    ``.asc``.

    Raises
    ------
    UnknownFormatError
        No writable format has this suffix.
    AcquisitionError
        The format cannot hold this recording (e.g. unequal rates in a CSV).
    """
    p = Path(path)
    fmt = _candidates(p, writable=True)[0]
    module = adapter(fmt)
    try:
        module.write(recording, p)
    except EpicycleError:
        raise
    except OSError as err:
        raise AcquisitionError(f"{p}: cannot write ({err.strerror or err})") from err


def open_stream(uri: str, *, config: GearboxConfig | None = None) -> Source:
    """Open a stream of recording blocks by URI.

    ``can://<interface>/<channel>?dbc=FILE``, ``replay://FILE?rate=1.0&block=N``,
    ``mcap://FILE?follow=1``.

    Raises
    ------
    UnknownFormatError
        Unknown scheme.
    MissingDependencyError
        The scheme's dependency is not installed.
    """
    scheme = urlsplit(uri).scheme.lower()
    for entry in STREAMS:
        if entry.scheme == scheme:
            module = _import_adapter(entry.module, entry.extra, entry.requires, f"{scheme}://")
            source: Source = getattr(module, entry.function)(uri, config)
            return source
    known = [f"{s.scheme}://" for s in STREAMS]
    raise UnknownFormatError(f"{uri}: unknown stream scheme {scheme!r}; known: {known}")
