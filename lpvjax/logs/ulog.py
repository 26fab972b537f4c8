"""PX4 ULog: :func:`read_ulog` (through pyulog) and :func:`write_ulog` (NumPy and struct, no pyulog).

The reader takes ``sensor_combined`` (every instance: ``imu0``, ``imu1``, ...), ``vehicle_attitude``,
``sensor_gps`` or ``vehicle_gps_position`` (fixes of type 3 or better; ``latitude_deg``/``longitude_deg``/
``altitude_msl_m`` or the older ``lat``/``lon`` in 1e-7 degrees and ``alt`` in mm), ``vehicle_air_data``,
``vehicle_magnetometer``, the heading of ``vehicle_local_position`` (else the attitude's yaw) and the in-air
window from ``vehicle_land_detected.landed`` (else from the barometric or GNSS altitude).

The writer follows the ULog format (header ``ULog\\x01\\x12\\x35``, version 1, start timestamp; a flag-bits
message; info, format and add-logged messages; data messages in time order), with packed fields (no padding
fields).  Times are whole microseconds and values float32, except the geodetic fix (float64 degrees and m).
"""

from __future__ import annotations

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
)
from .frames import quaternion_yaw, wrap_angle
from .geodetic import geodetic_to_ned, ned_to_geodetic
from .inair import in_air_from_altitude
from .records import interleave

__all__ = ["ULOG_MAGIC", "INSTALL_HINT", "read_ulog", "write_ulog", "ulog_truncation"]

#: The first 7 bytes of every ULog file (then the version byte).
ULOG_MAGIC = b"ULog\x01\x12\x35"

_TOPICS = (
    "sensor_combined",
    "vehicle_attitude",
    "sensor_gps",
    "vehicle_gps_position",
    "vehicle_air_data",
    "vehicle_magnetometer",
    "vehicle_local_position",
    "vehicle_land_detected",
)


# ---------------------------------------------------------------------------------------------------- reading


def ulog_truncation(path: str | os.PathLike) -> int:
    """Bytes missing from the last message of a ULog file (0 when it ends on a message boundary).

    Walks the message headers (``uint16`` size, ``uint8`` type) from the end of the 16-byte file header.
    """
    data = Path(path).read_bytes()
    ofs = 16
    n = len(data)
    while ofs + 3 <= n:
        (size,) = struct.unpack_from("<H", data, ofs)
        ofs += 3 + size
    return max(0, ofs - n) if ofs != n else 0


def _pyulog():
    try:
        import pyulog
    except ImportError:
        raise ConfigError(f"reading PX4 ULog needs pyulog, which is not installed: {INSTALL_HINT}") from None
    return pyulog


def _dataset(ulog, name: str, instance: int = 0) -> dict[str, np.ndarray] | None:
    for d in ulog.data_list:
        if d.name == name and d.multi_id == instance:
            return d.data
    return None


def _vec(data: dict[str, np.ndarray], name: str, k: int) -> np.ndarray:
    return np.stack([np.asarray(data[f"{name}[{i}]"], dtype=np.float64) for i in range(k)], axis=1)


def _seconds(data: dict[str, np.ndarray]) -> np.ndarray:
    return np.asarray(data["timestamp"], dtype=np.float64) * 1e-6


def _gnss(ulog, meta: dict[str, Any]) -> GnssStream | None:
    for topic in ("sensor_gps", "vehicle_gps_position"):
        d = _dataset(ulog, topic)
        if d is None:
            continue
        if "latitude_deg" in d:
            lat = np.asarray(d["latitude_deg"], dtype=np.float64)
            lon = np.asarray(d["longitude_deg"], dtype=np.float64)
            alt = np.asarray(d["altitude_msl_m"], dtype=np.float64)
        else:
            lat = np.asarray(d["lat"], dtype=np.float64) * 1e-7
            lon = np.asarray(d["lon"], dtype=np.float64) * 1e-7
            alt = np.asarray(d["alt"], dtype=np.float64) * 1e-3
        t = _seconds(d)
        fix = np.asarray(d["fix_type"]) >= 3 if "fix_type" in d else np.ones(t.size, dtype=bool)
        if "fix_type" in d and int((~fix).sum()):
            meta["gnss_no_fix_samples"] = int((~fix).sum())
        geo = np.stack([lat, lon, alt], axis=1)[fix]
        vel = None
        if all(f"vel_{a}_m_s" in d for a in "ned"):
            vel = np.stack([np.asarray(d[f"vel_{a}_m_s"], dtype=np.float64) for a in "ned"], axis=1)[fix]
            if "vel_ned_valid" in d and not np.all(np.asarray(d["vel_ned_valid"])[fix]):
                vel = None
        h_acc = np.asarray(d["eph"], dtype=np.float64)[fix] if "eph" in d else None
        v_acc = np.asarray(d["epv"], dtype=np.float64)[fix] if "epv" in d else None
        # an accuracy or velocity the receiver did not give (NaN) is left out, not a reason to drop the fix
        vel, h_acc, v_acc = (
            a if a is not None and np.all(np.isfinite(a)) else None for a in (vel, h_acc, v_acc)
        )
        t, (geo, vel, h_acc, v_acc) = clean("gnss", meta, t[fix], geo, vel, h_acc, v_acc)
        if t.size == 0 or geo is None:
            return None
        origin = (float(geo[0, 0]), float(geo[0, 1]), float(geo[0, 2]))
        meta["gnss_topic"] = topic
        return GnssStream(
            t, geodetic_to_ned(geo[:, 0], geo[:, 1], geo[:, 2], origin), origin, vel, h_acc, v_acc
        )
    return None


def _in_air_landed(ulog) -> tuple[float, float] | None:
    d = _dataset(ulog, "vehicle_land_detected")
    if d is None or "landed" not in d or len(d["landed"]) == 0:
        return None
    t = _seconds(d)
    landed = np.asarray(d["landed"]).astype(bool)
    up = np.flatnonzero(~landed)
    if up.size == 0:
        return None
    start = int(up[0])
    down = np.flatnonzero(landed[start:])
    t_end = float(t[start + int(down[0])]) if down.size else float(ulog.last_timestamp) * 1e-6
    t_start = float(t[start])
    return (t_start, t_end) if t_end > t_start else None


def read_ulog(path: str | os.PathLike) -> Flight:
    """A PX4 ULog file as a :class:`~lpvjax.logs.flight.Flight`.

    Parameters
    ----------
    path : path

    Returns
    -------
    Flight
        ``meta`` holds ``dropped_samples`` (repeated or backward samples per stream), ``truncated_bytes``
        (when the file ends inside a message: what is there is read), ``file_corruption`` (pyulog found
        damaged messages), ``in_air_source``.

    Raises
    ------
    ConfigError
        pyulog missing (``pip install 'lpvjax[logs]'``), a file that is not a ULog, or one with no IMU
        (``sensor_combined``) or no GNSS fix.
    """
    path = Path(path)
    pyulog = _pyulog()
    try:
        ulog = pyulog.ULog(str(path), message_name_filter_list=list(_TOPICS))
    except (pyulog.core.ULogException, struct.error, ValueError, IndexError, KeyError) as exc:
        msg = " ".join(str(exc).split())
        raise ConfigError(f"{path}: not a readable PX4 ULog ({msg}); give a .ulg file") from None
    meta: dict[str, Any] = {}
    missing = ulog_truncation(path)
    if missing:
        meta["truncated_bytes"] = missing
    if ulog.file_corruption:
        meta["file_corruption"] = True

    imu = []
    for d in sorted((d for d in ulog.data_list if d.name == "sensor_combined"), key=lambda d: d.multi_id):
        name = f"imu{d.multi_id}"
        t, (f, g) = clean(
            name, meta, _seconds(d.data), _vec(d.data, "accelerometer_m_s2", 3), _vec(d.data, "gyro_rad", 3)
        )
        if t.size:
            imu.append(ImuStream(t, f, g, name=name))
    if not imu:
        raise ConfigError(f"{path}: no IMU stream (sensor_combined) in the log; a Flight needs one")
    gnss = _gnss(ulog, meta)
    if gnss is None:
        raise ConfigError(
            f"{path}: no GNSS stream (sensor_gps or vehicle_gps_position with a 3-D fix) in the log; a Flight "
            "needs one"
        )

    attitude = None
    d = _dataset(ulog, "vehicle_attitude")
    if d is not None:
        t, (q,) = clean("attitude", meta, _seconds(d), _vec(d, "q", 4))
        if t.size:
            attitude = AttitudeStream(t, q / np.linalg.norm(q, axis=1, keepdims=True))

    heading = None
    d = _dataset(ulog, "vehicle_local_position")
    if d is not None and "heading" in d:
        t, (yaw,) = clean("heading", meta, _seconds(d), np.asarray(d["heading"], dtype=np.float64))
        if t.size:
            heading = HeadingStream(t, wrap_angle(yaw))
    if heading is None and attitude is not None:
        heading = HeadingStream(attitude.t, quaternion_yaw(attitude.quaternion))

    baro = None
    d = _dataset(ulog, "vehicle_air_data")
    if d is not None and "baro_alt_meter" in d:
        t, (alt,) = clean("baro", meta, _seconds(d), np.asarray(d["baro_alt_meter"], dtype=np.float64))
        if t.size:
            baro = BaroStream(t, alt)

    mag = None
    d = _dataset(ulog, "vehicle_magnetometer")
    if d is not None and "magnetometer_ga[0]" in d:
        t, (b,) = clean("mag", meta, _seconds(d), _vec(d, "magnetometer_ga", 3))
        if t.size:
            mag = MagStream(t, b)

    in_air = _in_air_landed(ulog)
    if in_air is not None:
        meta["in_air_source"] = InAirSource.LANDED
    else:
        in_air = (
            in_air_from_altitude(baro.t, baro.altitude)
            if baro is not None
            else in_air_from_altitude(gnss.t, -gnss.position[:, 2])
        )
        if in_air is not None:
            meta["in_air_source"] = InAirSource.ALTITUDE

    info = ulog.msg_info_dict
    vehicle = " ".join(str(info[k]) for k in ("sys_name", "ver_hw", "ver_sw") if info.get(k))
    return Flight(
        imu=tuple(imu),
        gnss=gnss,
        attitude=attitude,
        baro=baro,
        heading=heading,
        mag=mag,
        in_air=in_air,
        source=Source(str(path), LogFormat.ULOG, vehicle),
        meta=meta,
    )


# ---------------------------------------------------------------------------------------------------- writing

#: ULog type -> NumPy type (little-endian); ``bool`` is one byte.
_TYPES = {
    "uint64_t": "<u8",
    "int32_t": "<i4",
    "uint32_t": "<u4",
    "uint8_t": "u1",
    "bool": "u1",
    "float": "<f4",
    "double": "<f8",
}


def _message(kind: bytes, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), kind[0]) + payload


def _info(key: str, value: str) -> bytes:
    raw = value.encode("utf-8")
    k = f"char[{len(raw)}] {key}".encode()
    return _message(b"I", bytes([len(k)]) + k + raw)


class _Topic:
    """One topic's format and its data records (header, message id, fields), as a NumPy structured array."""

    def __init__(self, name: str, fields: list[tuple[str, str, int]], n: int, msg_id: int, multi_id: int = 0):
        self.name, self.fields, self.msg_id, self.multi_id = name, fields, msg_id, multi_id
        dtype = [("size", "<u2"), ("kind", "u1"), ("msg_id", "<u2")]
        dtype += [(f, _TYPES[ty], (k,)) if k else (f, _TYPES[ty]) for f, ty, k in fields]
        self.records = np.zeros(n, dtype=np.dtype(dtype))
        self.records["size"] = self.records.dtype.itemsize - 3
        self.records["kind"] = ord("D")
        self.records["msg_id"] = msg_id

    def format_message(self) -> bytes:
        body = ";".join(f"{ty}[{k}] {f}" if k else f"{ty} {f}" for f, ty, k in self.fields) + ";"
        return _message(b"F", f"{self.name}:{body}".encode())

    def add_message(self) -> bytes:
        return _message(b"A", struct.pack("<BH", self.multi_id, self.msg_id) + self.name.encode())


def _micros(t: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(t, dtype=np.float64) * 1e6).astype(np.uint64)


def write_ulog(flight: Flight, path: str | os.PathLike) -> None:
    """Write ``flight`` as a PX4 ULog file (atomically).

    Topics: ``sensor_combined`` (one instance per IMU), ``vehicle_attitude``, ``sensor_gps`` (float64
    degrees and metres, ``eph``/``epv``, NED velocity), ``vehicle_air_data``, ``vehicle_magnetometer``,
    ``vehicle_local_position`` (the heading only) and ``vehicle_land_detected`` (landed, then not landed
    over the in-air window, then landed).  The vibration stream and ``meta`` are not written.

    Parameters
    ----------
    flight : Flight
    path : path
    """
    topics: list[_Topic] = []

    def topic(name, fields, t, multi_id=0) -> _Topic:
        tp = _Topic(name, [("timestamp", "uint64_t", 0), *fields], len(t), len(topics), multi_id)
        tp.records["timestamp"] = _micros(t)
        topics.append(tp)
        return tp

    for k, s in enumerate(flight.imu):
        tp = topic("sensor_combined", [("gyro_rad", "float", 3), ("accelerometer_m_s2", "float", 3)], s.t, k)
        tp.records["gyro_rad"] = s.gyro
        tp.records["accelerometer_m_s2"] = s.specific_force
    if flight.attitude is not None:
        a = flight.attitude
        tp = topic("vehicle_attitude", [("timestamp_sample", "uint64_t", 0), ("q", "float", 4)], a.t)
        tp.records["timestamp_sample"] = _micros(a.t)
        tp.records["q"] = a.quaternion
    g = flight.gnss
    lat, lon, alt = ned_to_geodetic(g.position, g.origin)
    fields = [
        ("timestamp_sample", "uint64_t", 0),
        ("latitude_deg", "double", 0),
        ("longitude_deg", "double", 0),
        ("altitude_msl_m", "double", 0),
        ("eph", "float", 0),
        ("epv", "float", 0),
        ("vel_n_m_s", "float", 0),
        ("vel_e_m_s", "float", 0),
        ("vel_d_m_s", "float", 0),
        ("vel_ned_valid", "bool", 0),
        ("fix_type", "uint8_t", 0),
    ]
    tp = topic("sensor_gps", fields, g.t)
    r = tp.records
    r["timestamp_sample"] = _micros(g.t)
    r["latitude_deg"], r["longitude_deg"], r["altitude_msl_m"] = lat, lon, alt
    r["eph"] = np.nan if g.h_acc is None else g.h_acc
    r["epv"] = np.nan if g.v_acc is None else g.v_acc
    if g.velocity is not None:
        r["vel_n_m_s"], r["vel_e_m_s"], r["vel_d_m_s"] = g.velocity.T
        r["vel_ned_valid"] = 1
    r["fix_type"] = 3
    if flight.baro is not None:
        tp = topic("vehicle_air_data", [("baro_alt_meter", "float", 0)], flight.baro.t)
        tp.records["baro_alt_meter"] = flight.baro.altitude
    if flight.mag is not None:
        tp = topic("vehicle_magnetometer", [("magnetometer_ga", "float", 3)], flight.mag.t)
        tp.records["magnetometer_ga"] = flight.mag.field
    if flight.heading is not None:
        tp = topic("vehicle_local_position", [("heading", "float", 0)], flight.heading.t)
        tp.records["heading"] = flight.heading.yaw
    if flight.in_air is not None:
        t0 = min(float(s.t[0]) for s in flight.imu if len(s)) if any(len(s) for s in flight.imu) else 0.0
        times = np.array([min(t0, flight.in_air[0]), flight.in_air[0], flight.in_air[1]])
        if times[0] == times[1]:
            times = times[1:]
        tp = topic("vehicle_land_detected", [("landed", "bool", 0)], times)
        tp.records["landed"] = [1, 0, 1][-len(times) :]

    # the data section, every record in time order (ties: the topic order above)
    stamps = [tp.records["timestamp"] for tp in topics]
    body = interleave([tp.records for tp in topics], stamps)
    start = int(min(int(s.min()) for s in stamps if s.size)) if any(s.size for s in stamps) else 0
    head = ULOG_MAGIC + bytes([1]) + struct.pack("<Q", start)
    head += _message(b"B", bytes(16) + struct.pack("<3Q", 0, 0, 0))
    head += _info("sys_name", "lpvjax")
    if flight.source.vehicle:
        head += _info("ver_hw", flight.source.vehicle)
    head += b"".join(tp.format_message() for tp in dict((tp.name, tp) for tp in topics).values())
    head += b"".join(tp.add_message() for tp in topics)
    atomic_write_bytes(path, head + body)
