"""ArduPilot DataFlash ``.bin``: :func:`read_dataflash` (through pymavlink's DFReader) and :func:`write_dataflash`.

The reader takes ``IMU`` (every instance, by its ``I``/``Instance`` field, or the older ``IMU2``/``IMU3``
messages), the EKF's attitude ``XKQ`` (EKF3; else ``NKQ``, EKF2; else ``AHR2``) and heading ``XKF1.Yaw``
(else ``NKF1``), of core 0 where the log has several; ``GPS`` instance 0 with a 3-D fix (status >= 3) and its
``GPA`` accuracies; ``BARO``, ``MAG`` and ``VIBE`` of instance 0; the vehicle from the firmware's ``MSG``
lines, flight modes from ``MODE``; the in-air window from the events ``EV`` (28 not landed to 18 land
complete; else 10 armed to 11 disarmed), else from the barometric or GNSS altitude.  ``TimeUS`` is the clock.

The writer writes those messages (``FMT`` first, then the data in time order) with the field names the reader
takes; latitude and longitude in 1e-7 degrees, altitude in cm (ArduPilot's ``L`` and ``e`` types), the rest
float32.
"""

from __future__ import annotations

import contextlib
import io
import os
import struct
from pathlib import Path
from typing import Any

import numpy as np

from ..choices import InAirSource, LogFormat
from ..errors import ConfigError
from ..io import atomic_write_bytes
from .clean import clean
from .flight import (
    INSTALL_HINT,
    AttitudeStream,
    BaroStream,
    Flight,
    GnssStream,
    HeadingStream,
    ImuStream,
    MagStream,
    Source,
    VibrationStream,
)
from .frames import wrap_angle
from .geodetic import geodetic_to_ned, ned_to_geodetic
from .inair import in_air_from_altitude
from .records import interleave

__all__ = ["DATAFLASH_MAGIC", "INSTALL_HINT", "EVENTS", "read_dataflash", "write_dataflash"]

#: A DataFlash file starts with a FMT message: the two header bytes and FMT's type 0x80.
DATAFLASH_MAGIC = b"\xa3\x95\x80"

#: The GPS week the writer puts in its GPS messages.
GPS_WEEK = 2200

#: ArduPilot's ``EV`` ids the reader uses.
EVENTS = {
    "armed": 10,
    "disarmed": 11,
    "auto_armed": 15,
    "land_complete": 18,
    "set_home": 25,
    "not_landed": 28,
}

_TYPES = (
    "IMU",
    "IMU2",
    "IMU3",
    "XKQ",
    "NKQ",
    "NKQ1",
    "AHR2",
    "XKF1",
    "NKF1",
    "GPS",
    "GPA",
    "BARO",
    "MAG",
    "VIBE",
    "EV",
    "MSG",
    "MODE",
)


def _dfreader():
    try:
        from pymavlink import DFReader
    except ImportError:
        raise ConfigError(
            f"reading ArduPilot DataFlash logs needs pymavlink, which is not installed: {INSTALL_HINT}"
        ) from None
    return DFReader


def _instance(m) -> int:
    for name in ("I", "Instance", "C", "IMU"):
        v = getattr(m, name, None) if name in m.get_fieldnames() else None
        if v is not None:
            return int(v)
    return 0


def _collect(reader) -> dict[str, list[Any]]:
    out: dict[str, list[Any]] = {t: [] for t in _TYPES}
    while True:
        m = reader.recv_match(type=list(_TYPES))
        if m is None:
            return out
        kind = m.get_type()
        if kind in out:
            out[kind].append(m)


def _columns(msgs: list[Any], *names: str) -> np.ndarray:
    return np.array([[float(getattr(m, n)) for n in names] for m in msgs], dtype=np.float64).reshape(
        len(msgs), len(names)
    )


def _truncation(reader) -> int:
    """Bytes missing from the last message the reader indexed (0 when it is complete)."""
    offsets = getattr(reader, "offsets", None)
    if not offsets:
        return 0
    last = max(((o[-1], k) for k, o in enumerate(offsets) if len(o)), default=None)
    if last is None or last[1] not in reader.formats:
        return 0
    return max(0, int(last[0]) + int(reader.formats[last[1]].len) - int(reader.data_len))


def _in_air(ev: np.ndarray) -> tuple[tuple[float, float] | None, str | None]:
    """From ``EV`` rows ``(t, id)``: (not landed, land complete), else (armed, disarmed)."""
    for up, down in ((EVENTS["not_landed"], EVENTS["land_complete"]), (EVENTS["armed"], EVENTS["disarmed"])):
        starts = ev[ev[:, 1] == up, 0]
        if starts.size == 0:
            continue
        ends = ev[(ev[:, 1] == down) & (ev[:, 0] > starts[0]), 0]
        if ends.size:
            return (float(starts[0]), float(ends[0])), InAirSource.EVENTS
    return None, None


def read_dataflash(path: str | os.PathLike) -> Flight:
    """An ArduPilot DataFlash log as a :class:`~lpvjax.logs.flight.Flight`.

    Parameters
    ----------
    path : path

    Returns
    -------
    Flight
        ``meta`` holds ``dropped_samples`` (repeated or backward samples per stream), ``truncated_bytes``
        (the file ends inside its last message: what is there is read), ``reader_messages`` (lines pymavlink
        printed about damaged bytes), ``estimator`` (the messages attitude and heading came from, of core
        0), ``modes`` (``(t, mode number)`` changes), ``in_air_source``.

    Raises
    ------
    ConfigError
        pymavlink missing (``pip install 'lpvjax[logs]'``), a file that is not a DataFlash log, or one with no
        IMU or no GNSS fix.
    """
    path = Path(path)
    DFReader = _dfreader()
    with open(path, "rb") as fh:
        head = fh.read(len(DATAFLASH_MAGIC))
    if head != DATAFLASH_MAGIC:
        raise ConfigError(
            f"{path}: not an ArduPilot DataFlash log (no FMT header 0xA3 0x95 0x80); give a .bin file"
        )
    said = io.StringIO()
    try:
        with contextlib.redirect_stderr(said), contextlib.redirect_stdout(said):
            reader = DFReader.DFReader_binary(str(path))
            msgs = _collect(reader)
    except (struct.error, ValueError, IndexError, KeyError, TypeError) as exc:
        msg = " ".join(str(exc).split())
        raise ConfigError(f"{path}: not a readable DataFlash log ({msg})") from None
    meta: dict[str, Any] = {}
    missing = _truncation(reader)
    if missing:
        meta["truncated_bytes"] = missing
    lines = [ln for ln in said.getvalue().splitlines() if ln.strip()]
    if lines:
        meta["reader_messages"] = len(lines)

    imu = _imu(msgs, meta)
    if not imu:
        raise ConfigError(f"{path}: no IMU stream (IMU messages) in the log; a Flight needs one")
    gnss = _gnss(msgs, meta)
    if gnss is None:
        raise ConfigError(
            f"{path}: no GNSS stream (GPS messages with a 3-D fix) in the log; a Flight needs one"
        )

    attitude = heading = None
    for kind in ("XKQ", "NKQ", "NKQ1", "AHR2"):
        rows = [m for m in msgs[kind] if kind == "AHR2" or _instance(m) == 0]
        if rows:
            t, (q,) = clean(
                "attitude",
                meta,
                _columns(rows, "TimeUS")[:, 0] * 1e-6,
                _columns(rows, "Q1", "Q2", "Q3", "Q4"),
            )
            if t.size:
                attitude = AttitudeStream(t, q / np.linalg.norm(q, axis=1, keepdims=True))
                meta["estimator"] = kind
                break
    for kind in ("XKF1", "NKF1"):
        rows = [m for m in msgs[kind] if _instance(m) == 0]
        if rows:
            t, (yaw,) = clean(
                "heading", meta, _columns(rows, "TimeUS")[:, 0] * 1e-6, _columns(rows, "Yaw")[:, 0]
            )
            if t.size:
                heading = HeadingStream(t, wrap_angle(np.radians(yaw)))
                meta["estimator"] = f"{meta.get('estimator', '')}+{kind}".strip("+")
                break

    baro = _single(msgs["BARO"], ("Alt",), "baro", meta)
    baro = None if baro is None else BaroStream(baro[0], baro[1][:, 0])
    mag = _single(msgs["MAG"], ("MagX", "MagY", "MagZ"), "mag", meta)
    mag = None if mag is None else MagStream(mag[0], mag[1] * 1e-3)  # milligauss
    vibration = None
    rows = [m for m in msgs["VIBE"] if _instance(m) == 0]
    if rows:
        clip = _columns(rows, "Clip")[:, 0] if "Clip" in rows[0].get_fieldnames() else None
        t, (level, clip) = clean(
            "vibration",
            meta,
            _columns(rows, "TimeUS")[:, 0] * 1e-6,
            _columns(rows, "VibeX", "VibeY", "VibeZ"),
            clip,
        )
        if t.size:
            vibration = VibrationStream(t, level, clip)

    ev = _columns(msgs["EV"], "TimeUS", "Id") * np.array([1e-6, 1.0])
    in_air, how = _in_air(ev)
    if in_air is None:
        in_air = (
            in_air_from_altitude(baro.t, baro.altitude)
            if baro is not None
            else in_air_from_altitude(gnss.t, -gnss.position[:, 2])
        )
        how = InAirSource.ALTITUDE if in_air is not None else None
    if how is not None:
        meta["in_air_source"] = how
    if msgs["MODE"]:
        meta["modes"] = [
            (round(float(m.TimeUS) * 1e-6, 3), int(m.ModeNum if "ModeNum" in m.get_fieldnames() else m.Mode))
            for m in msgs["MODE"]
        ]

    text = [str(m.Message) for m in msgs["MSG"]]
    # the firmware's banner and frame lines, else the first text line
    firmware = [s for s in text if s.startswith(("Ardu", "APM:"))][:1] + [
        s for s in text if s.startswith("Frame:")
    ][:1]
    vehicle = "; ".join(firmware or text[:1])
    return Flight(
        imu=tuple(imu),
        gnss=gnss,
        attitude=attitude,
        baro=baro,
        heading=heading,
        mag=mag,
        vibration=vibration,
        in_air=in_air,
        source=Source(str(path), LogFormat.DATAFLASH, vehicle),
        meta=meta,
    )


def _imu(msgs: dict[str, list[Any]], meta: dict[str, Any]) -> list[ImuStream]:
    groups: dict[int, list[Any]] = {}
    for m in msgs["IMU"]:
        groups.setdefault(_instance(m), []).append(m)
    for k, kind in ((1, "IMU2"), (2, "IMU3")):  # the older firmware's messages per instance
        if msgs[kind] and k not in groups:
            groups[k] = msgs[kind]
    out = []
    for k in sorted(groups):
        rows, name = groups[k], f"imu{k}"
        t, (f, g) = clean(
            name,
            meta,
            _columns(rows, "TimeUS")[:, 0] * 1e-6,
            _columns(rows, "AccX", "AccY", "AccZ"),
            _columns(rows, "GyrX", "GyrY", "GyrZ"),
        )
        if t.size:
            out.append(ImuStream(t, f, g, name=name))
    return out


def _single(rows: list[Any], names: tuple[str, ...], label: str, meta: dict[str, Any]):
    rows = [m for m in rows if _instance(m) == 0]
    if not rows:
        return None
    t, (x,) = clean(label, meta, _columns(rows, "TimeUS")[:, 0] * 1e-6, _columns(rows, *names))
    return (t, x) if t.size else None


def _gnss(msgs: dict[str, list[Any]], meta: dict[str, Any]) -> GnssStream | None:
    rows = [m for m in msgs["GPS"] if _instance(m) == 0 and int(m.Status) >= 3]
    dropped = sum(1 for m in msgs["GPS"] if _instance(m) == 0) - len(rows)
    if dropped:
        meta["gnss_no_fix_samples"] = dropped
    if not rows:
        return None
    t = _columns(rows, "TimeUS")[:, 0] * 1e-6
    geo = _columns(rows, "Lat", "Lng", "Alt")
    spd, crs, vz = _columns(rows, "Spd", "GCrs", "VZ").T
    crs = np.radians(crs)
    vel = np.stack([spd * np.cos(crs), spd * np.sin(crs), vz], axis=1)
    # the accuracies: the GPA logged with the same TimeUS (ArduPilot writes both in one go)
    gpa = [m for m in msgs["GPA"] if _instance(m) == 0]
    h_acc = v_acc = None
    if gpa:
        tg = _columns(gpa, "TimeUS")[:, 0] * 1e-6
        acc = _columns(gpa, "HAcc", "VAcc")
        j = np.clip(np.searchsorted(tg, t), 0, tg.size - 1)
        if np.all(np.abs(tg[j] - t) < 1e-3):
            h_acc, v_acc = acc[j, 0], acc[j, 1]
        else:
            meta["gnss_accuracy"] = "GPA not matched to every GPS sample; left out"
    t, (geo, vel, h_acc, v_acc) = clean("gnss", meta, t, geo, vel, h_acc, v_acc)
    if t.size == 0 or geo is None:
        return None
    origin = (float(geo[0, 0]), float(geo[0, 1]), float(geo[0, 2]))
    return GnssStream(t, geodetic_to_ned(geo[:, 0], geo[:, 1], geo[:, 2], origin), origin, vel, h_acc, v_acc)


# ---------------------------------------------------------------------------------------------------- writing


class _Message:
    """One message type: its FMT record and its data records as a NumPy structured array."""

    _NUMPY = {"Q": "<u8", "B": "u1", "H": "<u2", "f": "<f4", "L": "<i4", "e": "<i4", "I": "<u4", "Z": "S64"}

    def __init__(self, type_id: int, name: str, fmt: str, columns: tuple[str, ...], n: int):
        self.type_id, self.name, self.fmt, self.columns = type_id, name, fmt, columns
        dtype = [("h1", "u1"), ("h2", "u1"), ("type", "u1")] + [
            (c, self._NUMPY[k]) for c, k in zip(columns, fmt)
        ]
        self.records = np.zeros(n, dtype=np.dtype(dtype))
        self.records["h1"], self.records["h2"], self.records["type"] = 0xA3, 0x95, type_id

    def fmt_record(self) -> bytes:
        return b"\xa3\x95\x80" + struct.pack(
            "<BB4s16s64s",
            self.type_id,
            self.records.dtype.itemsize,
            self.name.encode(),
            self.fmt.encode(),
            ",".join(self.columns).encode(),
        )


def _micros(t: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(t, dtype=np.float64) * 1e6).astype(np.uint64)


def write_dataflash(flight: Flight, path: str | os.PathLike) -> None:
    """Write ``flight`` as an ArduPilot DataFlash log (atomically) that pymavlink's DFReader reads.

    Messages: ``IMU`` (one instance per IMU stream), ``XKQ`` and ``XKF1`` (the yaw only) as core 0, ``GPS``
    and ``GPA``, ``BARO``, ``MAG`` (milligauss), ``VIBE``, ``EV`` (28 not landed and 18 land complete at the
    in-air window) and ``MSG`` (the vehicle string).  ``meta`` is not written.

    Parameters
    ----------
    flight : Flight
    path : path
    """
    msgs: list[_Message] = []
    stamps: list[np.ndarray] = []

    type_ids: dict[str, int] = {}

    def add(name: str, fmt: str, columns: tuple[str, ...], t: np.ndarray) -> np.ndarray:
        """A table of ``name`` records at times ``t`` (one table per instance: each keeps its own order)."""
        type_id = type_ids.setdefault(name, 0x81 + len(type_ids))
        m = _Message(type_id, name, "Q" + fmt, ("TimeUS", *columns), len(t))
        m.records["TimeUS"] = _micros(t)
        msgs.append(m)
        stamps.append(m.records["TimeUS"])
        return m.records

    for k, s in enumerate(flight.imu):
        r = add("IMU", "Bffffff", ("I", "GyrX", "GyrY", "GyrZ", "AccX", "AccY", "AccZ"), s.t)
        r["I"] = int(s.name[3:]) if s.name.startswith("imu") and s.name[3:].isdigit() else k
        r["GyrX"], r["GyrY"], r["GyrZ"] = s.gyro.T
        r["AccX"], r["AccY"], r["AccZ"] = s.specific_force.T
    if flight.attitude is not None:
        r = add("XKQ", "Bffff", ("C", "Q1", "Q2", "Q3", "Q4"), flight.attitude.t)
        for i, c in enumerate(("Q1", "Q2", "Q3", "Q4")):
            r[c] = flight.attitude.quaternion[:, i]
    if flight.heading is not None:
        r = add("XKF1", "Bf", ("C", "Yaw"), flight.heading.t)
        r["Yaw"] = np.degrees(flight.heading.yaw)
    g = flight.gnss
    lat, lon, alt = ned_to_geodetic(g.position, g.origin)
    cols = ("I", "Status", "GMS", "GWk", "NSats", "Lat", "Lng", "Alt", "Spd", "GCrs", "VZ")
    r = add("GPS", "BBIHBLLefff", cols, g.t)
    # a GPS week and time of week (the flight's own clock from the start of week GPS_WEEK): pymavlink sets
    # its clock from them
    r["Status"], r["NSats"], r["GWk"], r["GMS"] = 3, 12, GPS_WEEK, np.round(g.t * 1e3)
    r["Lat"], r["Lng"], r["Alt"] = np.round(lat * 1e7), np.round(lon * 1e7), np.round(alt * 100)
    if g.velocity is not None:
        r["Spd"] = np.hypot(g.velocity[:, 0], g.velocity[:, 1])
        r["GCrs"] = np.mod(np.degrees(np.arctan2(g.velocity[:, 1], g.velocity[:, 0])), 360.0)
        r["VZ"] = g.velocity[:, 2]
    if g.h_acc is not None and g.v_acc is not None:
        r = add("GPA", "BffI", ("I", "HAcc", "VAcc", "SMS"), g.t)
        r["HAcc"], r["VAcc"], r["SMS"] = g.h_acc, g.v_acc, np.round(g.t * 1e3)
    if flight.baro is not None:
        r = add("BARO", "Bf", ("I", "Alt"), flight.baro.t)
        r["Alt"] = flight.baro.altitude
    if flight.mag is not None:
        r = add("MAG", "Bfff", ("I", "MagX", "MagY", "MagZ"), flight.mag.t)
        r["MagX"], r["MagY"], r["MagZ"] = (flight.mag.field * 1e3).T
    if flight.vibration is not None:
        v = flight.vibration
        r = add("VIBE", "BfffI", ("IMU", "VibeX", "VibeY", "VibeZ", "Clip"), v.t)
        r["VibeX"], r["VibeY"], r["VibeZ"] = v.level.T
        if v.clip is not None:
            r["Clip"] = v.clip
    if flight.in_air is not None:
        r = add("EV", "B", ("Id",), np.array(flight.in_air))
        r["Id"] = [EVENTS["not_landed"], EVENTS["land_complete"]]
    t0 = min(float(s.t[0]) for s in flight.imu if len(s)) if any(len(s) for s in flight.imu) else 0.0
    if flight.source.vehicle:
        r = add("MSG", "Z", ("Message",), np.array([t0]))
        r["Message"] = flight.source.vehicle.encode()[:64]

    # the FMT records first, then every record in time order
    body = interleave([m.records for m in msgs], stamps)
    fmt_self = b"\xa3\x95\x80" + struct.pack(
        "<BB4s16s64s", 0x80, 89, b"FMT", b"BBnNZ", b"Type,Length,Name,Format,Columns"
    )
    head = fmt_self + b"".join(m.fmt_record() for m in {m.type_id: m for m in msgs}.values())
    atomic_write_bytes(path, head + body)
