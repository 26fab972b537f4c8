"""The typed record of one flight, as read from a log: :class:`Flight` and its streams.

Every stream keeps its own clock: ``t`` in seconds (float64, the log's boot clock), strictly increasing.  The
frames are those of the estimator and the IMU: NED for the navigation frame, FRD (forward-right-down) for the
body; a quaternion is ``w, x, y, z`` and rotates body vectors into NED.  Positions are metres in a local NED
frame whose origin is the first GNSS fix (:mod:`lpvjax.logs.geodetic`).

A stream checks itself when it is made (shapes, finite values, a strictly increasing clock) and says in one
line which stream and what to change (:class:`~lpvjax.errors.ConfigError`): the readers clean a log's
repeated or backward samples before they build one.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, ClassVar, Self

import numpy as np

from ..choices import InAirSource, LogFormat
from ..errors import ConfigError

__all__ = [
    "INSTALL_HINT",
    "ImuStream",
    "AttitudeStream",
    "GnssStream",
    "BaroStream",
    "HeadingStream",
    "MagStream",
    "VibrationStream",
    "Source",
    "StreamInfo",
    "Flight",
]

#: How to install the readers of real logs (an extra: the core install reads none).
INSTALL_HINT = "pip install 'lpvjax[logs]'"

#: How far a logged attitude quaternion's norm may be from 1 (float32 logging rounds it).
QUATERNION_NORM_TOL = 1e-3


def _time(t: Any, label: str) -> np.ndarray:
    arr = np.asarray(t, dtype=np.float64)
    if arr.ndim != 1:
        raise ConfigError(f"flight stream {label}: t must be 1-D seconds, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        i = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise ConfigError(f"flight stream {label}: t[{i}] is not finite; drop the sample")
    bad = np.flatnonzero(np.diff(arr) <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise ConfigError(
            f"flight stream {label}: t is not strictly increasing at sample {i} ({arr[i - 1]!r} then "
            f"{arr[i]!r}); drop repeated or backward samples"
        )
    return arr


def _rows(x: Any, n: int, width: int, label: str, name: str) -> np.ndarray:
    arr = np.asarray(x, dtype=np.float64)
    want = (n,) if width == 0 else (n, width)
    if arr.shape != want:
        raise ConfigError(
            f"flight stream {label}: {name} must have shape {want} (one row per t), got {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        i = int(np.flatnonzero(~np.all(np.isfinite(arr.reshape(n, -1)), axis=1))[0])
        raise ConfigError(f"flight stream {label}: {name} row {i} is not finite; drop the sample")
    return arr


@dataclass(frozen=True, eq=False)
class _Stream:
    """A clock ``t`` and arrays with one row per sample; subclasses list them in ``_ARRAYS``."""

    #: The stream's name in :meth:`Flight.streams` and in error messages.
    STREAM: ClassVar[str] = ""
    #: ``(field, width)`` of each array: width 0 is one value per sample.
    _ARRAYS: ClassVar[tuple[tuple[str, int], ...]] = ()
    #: Arrays that may be absent (None).
    _OPTIONAL: ClassVar[frozenset[str]] = frozenset()

    t: np.ndarray

    @property
    def label(self) -> str:
        return self.STREAM

    def __post_init__(self) -> None:
        t = _time(self.t, self.label)
        object.__setattr__(self, "t", t)
        for name, width in self._ARRAYS:
            value = getattr(self, name)
            if value is None:
                if name not in self._OPTIONAL:
                    raise ConfigError(f"flight stream {self.label}: {name} is required")
                continue
            object.__setattr__(self, name, _rows(value, t.size, width, self.label, name))

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def rate(self) -> float:
        """Sample rate (Hz) as logged: one over the median interval (a pause in logging leaves it alone); NaN
        with fewer than two samples."""
        if self.t.size < 2:
            return float("nan")
        return float(1.0 / np.median(np.diff(self.t)))

    @property
    def longest_gap(self) -> float:
        """The longest interval between two samples (s); 0 with fewer than two samples."""
        return float(np.max(np.diff(self.t))) if self.t.size >= 2 else 0.0

    def window(self, t0: float, t1: float) -> Self:
        """The samples with ``t0 <= t <= t1``."""
        keep = (self.t >= t0) & (self.t <= t1)
        changes: dict[str, Any] = {"t": self.t[keep]}
        for name, _ in self._ARRAYS:
            value = getattr(self, name)
            changes[name] = None if value is None else value[keep]
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True, eq=False)
class ImuStream(_Stream):
    """One IMU: specific force (m/s², body FRD, gravity excluded: about ``(0, 0, -9.8)`` at rest) and angular
    rate (rad/s, body FRD), as logged.

    Parameters
    ----------
    t : (n,) seconds
    specific_force : (n, 3) m/s²
    gyro : (n, 3) rad/s
    name : str
        ``imu0``, ``imu1``, ... by the log's instance number.
    """

    STREAM: ClassVar[str] = "imu"
    _ARRAYS: ClassVar[tuple[tuple[str, int], ...]] = (("specific_force", 3), ("gyro", 3))

    specific_force: np.ndarray
    gyro: np.ndarray
    name: str = "imu0"

    @property
    def label(self) -> str:
        return self.name


@dataclass(frozen=True, eq=False)
class AttitudeStream(_Stream):
    """The estimator's attitude: quaternion ``w, x, y, z`` rotating body FRD vectors into NED.

    Parameters
    ----------
    t : (n,) seconds
    quaternion : (n, 4)
        Unit norm within :data:`QUATERNION_NORM_TOL`.
    """

    STREAM: ClassVar[str] = "attitude"
    _ARRAYS: ClassVar[tuple[tuple[str, int], ...]] = (("quaternion", 4),)

    quaternion: np.ndarray

    def __post_init__(self) -> None:
        super().__post_init__()
        norm = np.linalg.norm(self.quaternion, axis=1)
        bad = np.flatnonzero(np.abs(norm - 1.0) > QUATERNION_NORM_TOL)
        if bad.size:
            i = int(bad[0])
            raise ConfigError(
                f"flight stream attitude: quaternion row {i} has norm {norm[i]:.6g}; give unit quaternions "
                "(w, x, y, z)"
            )


@dataclass(frozen=True, eq=False)
class GnssStream(_Stream):
    """GNSS fixes as NED positions (m) about ``origin``, the first fix.

    Parameters
    ----------
    t : (n,) seconds
    position : (n, 3) m, NED about ``origin``
    origin : (lat_deg, lon_deg, alt_m)
        WGS-84 latitude, longitude (degrees) and altitude (m) of the local frame's origin.
    velocity : (n, 3) m/s NED, optional
    h_acc, v_acc : (n,) m, optional
        The receiver's horizontal and vertical accuracy estimates.
    """

    STREAM: ClassVar[str] = "gnss"
    _ARRAYS: ClassVar[tuple[tuple[str, int], ...]] = (
        ("position", 3),
        ("velocity", 3),
        ("h_acc", 0),
        ("v_acc", 0),
    )
    _OPTIONAL: ClassVar[frozenset[str]] = frozenset({"velocity", "h_acc", "v_acc"})

    position: np.ndarray
    origin: tuple[float, float, float]
    velocity: np.ndarray | None = None
    h_acc: np.ndarray | None = None
    v_acc: np.ndarray | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        origin = tuple(float(v) for v in self.origin)
        if len(origin) != 3 or not all(np.isfinite(origin)) or abs(origin[0]) > 90:
            raise ConfigError(
                f"flight stream gnss: origin must be finite (lat_deg, lon_deg, alt_m) with |lat| <= 90, got "
                f"{self.origin!r}"
            )
        object.__setattr__(self, "origin", origin)


@dataclass(frozen=True, eq=False)
class BaroStream(_Stream):
    """Barometric altitude (m, up, about the log's own reference)."""

    STREAM: ClassVar[str] = "baro"
    _ARRAYS: ClassVar[tuple[tuple[str, int], ...]] = (("altitude", 0),)

    altitude: np.ndarray


@dataclass(frozen=True, eq=False)
class HeadingStream(_Stream):
    """Yaw (rad, from north towards east, in ``(-pi, pi]``) from the estimator or the compass."""

    STREAM: ClassVar[str] = "heading"
    _ARRAYS: ClassVar[tuple[tuple[str, int], ...]] = (("yaw", 0),)

    yaw: np.ndarray


@dataclass(frozen=True, eq=False)
class MagStream(_Stream):
    """Magnetic field (gauss, body FRD), as logged."""

    STREAM: ClassVar[str] = "mag"
    _ARRAYS: ClassVar[tuple[tuple[str, int], ...]] = (("field", 3),)

    field: np.ndarray


@dataclass(frozen=True, eq=False)
class VibrationStream(_Stream):
    """Vibration level (m/s², per body axis) and the accelerometer's clipping count, when logged."""

    STREAM: ClassVar[str] = "vibration"
    _ARRAYS: ClassVar[tuple[tuple[str, int], ...]] = (("level", 3), ("clip", 0))
    _OPTIONAL: ClassVar[frozenset[str]] = frozenset({"clip"})

    level: np.ndarray
    clip: np.ndarray | None = None


@dataclass(frozen=True)
class Source:
    """Where a flight came from: the file, its format and the vehicle/firmware it names."""

    path: str = ""
    format: LogFormat = LogFormat.MEMORY
    vehicle: str = ""


@dataclass(frozen=True)
class StreamInfo:
    """One stream of a flight, as :meth:`Flight.streams` lists it."""

    name: str
    count: int
    #: One over the median sample interval.
    rate_hz: float
    t_start: float
    t_end: float
    #: The longest interval between two samples (s): a pause in logging.
    longest_gap_s: float


@dataclass(frozen=True, eq=False)
class Flight:
    """One flight: the streams of a log, each on its own clock, with the in-air window.

    Parameters
    ----------
    imu : tuple of ImuStream
        At least one.
    gnss : GnssStream
    attitude, baro, heading, mag, vibration : optional streams
    in_air : (t_start, t_end) seconds, optional
        The window the vehicle flew; ``meta["in_air_source"]`` says what it was read from
        (:class:`~lpvjax.choices.InAirSource`).
    source : Source
    meta : dict
        What a reader noted: samples it dropped, a truncated file, the EKF core it took, ...

    Raises
    ------
    ConfigError
        A stream of the wrong shape, with non-finite values or a clock that is not strictly increasing (the
        message names the stream), no IMU, or an in-air window that is not ``t_start < t_end``.
    """

    imu: tuple[ImuStream, ...]
    gnss: GnssStream
    attitude: AttitudeStream | None = None
    baro: BaroStream | None = None
    heading: HeadingStream | None = None
    mag: MagStream | None = None
    vibration: VibrationStream | None = None
    in_air: tuple[float, float] | None = None
    source: Source = Source()
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        imu = tuple(self.imu)
        if not imu or not all(isinstance(s, ImuStream) for s in imu):
            raise ConfigError("flight stream imu: give at least one ImuStream")
        if len({s.name for s in imu}) != len(imu):
            raise ConfigError(f"flight stream imu: names must differ, got {[s.name for s in imu]}")
        object.__setattr__(self, "imu", imu)
        if not isinstance(self.gnss, GnssStream):
            raise ConfigError("flight stream gnss: give a GnssStream")
        if self.in_air is not None:
            t0, t1 = (float(v) for v in self.in_air)
            if not (np.isfinite(t0) and np.isfinite(t1) and t0 < t1):
                raise ConfigError(
                    f"flight in_air: must be (t_start, t_end) with t_start < t_end, got {self.in_air}"
                )
            object.__setattr__(self, "in_air", (t0, t1))
        object.__setattr__(self, "meta", dict(self.meta))

    def _named(self) -> list[tuple[str, _Stream]]:
        out: list[tuple[str, _Stream]] = [(s.name, s) for s in self.imu]
        for name in ("attitude", "gnss", "baro", "heading", "mag", "vibration"):
            stream = getattr(self, name)
            if stream is not None:
                out.append((name, stream))
        return out

    def streams(self) -> tuple[StreamInfo, ...]:
        """Every stream present: its sample count, rate as logged (Hz), first and last time, longest gap."""
        out = []
        for name, s in self._named():
            t0, t1 = (float(s.t[0]), float(s.t[-1])) if len(s) else (float("nan"), float("nan"))
            out.append(StreamInfo(name, len(s), s.rate, t0, t1, s.longest_gap))
        return tuple(out)

    @property
    def duration(self) -> float:
        """Seconds from the first to the last sample of any stream."""
        starts = [s.t[0] for _, s in self._named() if len(s)]
        ends = [s.t[-1] for _, s in self._named() if len(s)]
        return float(max(ends) - min(starts)) if starts else 0.0

    def window(self, t0: float, t1: float) -> Flight:
        """The flight between ``t0`` and ``t1`` (s, inclusive): every stream cut, the in-air window clipped."""
        in_air = None
        if self.in_air is not None:
            a, b = max(self.in_air[0], t0), min(self.in_air[1], t1)
            in_air = (a, b) if a < b else None
        meta = dict(self.meta, window=(float(t0), float(t1)))
        if in_air is None:
            meta.pop("in_air_source", None)
        return dataclasses.replace(
            self,
            imu=tuple(s.window(t0, t1) for s in self.imu),
            gnss=self.gnss.window(t0, t1),
            attitude=None if self.attitude is None else self.attitude.window(t0, t1),
            baro=None if self.baro is None else self.baro.window(t0, t1),
            heading=None if self.heading is None else self.heading.window(t0, t1),
            mag=None if self.mag is None else self.mag.window(t0, t1),
            vibration=None if self.vibration is None else self.vibration.window(t0, t1),
            in_air=in_air,
            meta=meta,
        )

    def summary(self) -> str:
        """A few lines: the source, each stream's count and rate, the in-air window and the duration."""
        src = self.source
        head = f"{src.path or '(in memory)'} [{src.format}]" + (f" {src.vehicle}" if src.vehicle else "")
        lines = [head, f"  duration {self.duration:.1f} s"]
        for info in self.streams():
            # a gap of more than ten intervals: logging paused
            gap = f"  gap {info.longest_gap_s:.1f} s" if info.longest_gap_s * info.rate_hz > 10 else ""
            lines.append(
                f"  {info.name:<10} {info.count:>7} samples {info.rate_hz:7.2f} Hz  "
                f"t {info.t_start:.2f} .. {info.t_end:.2f} s{gap}"
            )
        if self.in_air is None:
            lines.append("  in air     unknown")
        else:
            how = self.meta.get("in_air_source", InAirSource.GIVEN)
            a, b = self.in_air
            lines.append(f"  in air     {a:.2f} .. {b:.2f} s ({b - a:.1f} s, from {how})")
        notes = [
            f"{k}={len(v)} entries" if isinstance(v, list) else f"{k}={v}"
            for k, v in sorted(self.meta.items())
            if k != "in_air_source"
        ]
        if notes:
            lines.append("  notes      " + ", ".join(notes))
        return "\n".join(lines)
