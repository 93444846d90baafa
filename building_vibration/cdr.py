# Copyright 2026 building_vibration developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Exact CDR (little-endian, XCDR1) payloads of the messages this package publishes.

The bytes are what a ROS 2 publisher puts on the wire and what a ``raw=True``
subscription in another process delivers: the 4-byte encapsulation header
``00 01 00 00`` followed by the fields, each aligned to its own size measured from the
end of the header, every padding byte zero, and the whole payload zero-padded to a
multiple of 4 bytes (measured here: Fast DDS pads between processes, e.g. a 1,557-byte
String arrived as 1,560 bytes; within one process it arrived unpadded).  (``rclpy.serialization.
serialize_message`` was seen to leave uninitialised padding, so recorded files never
use it; see docs/recording.md.)

Two ways in:

- :func:`encode_joint_state`, :func:`encode_imu`, :func:`encode_string`,
  :func:`encode_float64_multi_array`, :func:`encode_clock` build one payload;
- :func:`encode_vector_pair` builds geometry_msgs/AccelStamped and WrenchStamped (the
  same layout: a header and two Vector3);
- :class:`JointStateBatch`, :class:`ImuBatch` and :class:`VectorPairBatch` build many
  payloads of one fixed layout at once (a numpy structured template, for the offline
  writer: an hour at 200 Hz is 2.88 million messages).

Decoders (:func:`decode_joint_state`, :func:`decode_imu`, :func:`decode_string`,
:func:`decode_float64_multi_array`, :func:`decode_clock`) raise :class:`CdrError` for a
payload that does not fit its type.  No ROS import.
"""

from __future__ import annotations

import functools
import struct
from typing import Any, NamedTuple, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from building_vibration.errors import BuildingVibrationError

__all__ = ["CdrError", "ENCAPSULATION", "encode_joint_state", "encode_imu", "encode_string",
           "encode_float64_multi_array", "encode_clock", "JointStateBatch", "ImuBatch",
           "JointStateData", "ImuData", "decode_joint_state", "JointStateDecoder",
           "decode_imu", "decode_string", "decode_float64_multi_array", "decode_clock",
           "decode_stamp", "encode_vector_pair", "decode_vector_pair", "VectorPairBatch"]

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR_LE, no options
_HEADER = len(ENCAPSULATION)


class CdrError(BuildingVibrationError, ValueError):
    """A payload that is not a valid CDR encoding of the expected message type."""


class _Writer:
    """Appends CDR primitives with alignment relative to the end of the header."""

    def __init__(self) -> None:
        self.buf = bytearray(ENCAPSULATION)

    def payload(self) -> bytes:
        """The finished payload, zero-padded to a multiple of 4 bytes."""
        return bytes(self.buf) + b"\x00" * (-len(self.buf) % 4)

    def align(self, size: int) -> None:
        pad = (-(len(self.buf) - _HEADER)) % size
        self.buf += b"\x00" * pad

    def u32(self, value: int) -> None:
        self.align(4)
        self.buf += struct.pack("<I", value)

    def i32(self, value: int) -> None:
        self.align(4)
        self.buf += struct.pack("<i", value)

    def string(self, text: str) -> None:
        data = text.encode("utf-8")
        self.u32(len(data) + 1)
        self.buf += data + b"\x00"

    def doubles(self, values: Sequence[float] | NDArray[np.float64], *, sequence: bool) -> int:
        """Write float64 values (a sequence with its length); return their offset."""
        if sequence:
            self.u32(len(values))
            if len(values) == 0:  # Fast CDR aligns only when there is an element
                return len(self.buf)
        self.align(8)
        start = len(self.buf)
        self.buf += np.asarray(values, dtype="<f8").tobytes()
        return start

    def header(self, stamp_ns: int, frame_id: str) -> int:
        sec, nsec = _split_stamp(stamp_ns)
        start = len(self.buf)
        self.i32(sec)
        self.u32(nsec)
        self.string(frame_id)
        return start


_SEC_MIN, _SEC_MAX = -2 ** 31, 2 ** 31 - 1


def _split_stamp(stamp_ns: int) -> tuple[int, int]:
    """builtin_interfaces/Time (sec int32, nanosec) of a stamp [ns]."""
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    if not _SEC_MIN <= sec <= _SEC_MAX:
        raise CdrError(f"stamp {stamp_ns} ns is outside builtin_interfaces/Time (int32 "
                       f"seconds, {_SEC_MIN} to {_SEC_MAX} s)")
    return sec, nsec


class _Reader:
    """Reads CDR primitives; every overrun is a :class:`CdrError`."""

    def __init__(self, data: bytes, type_name: str) -> None:
        if len(data) < _HEADER or data[:2] != ENCAPSULATION[:2]:
            raise CdrError(f"{type_name}: not a little-endian CDR payload (header "
                           f"{bytes(data[:4]).hex() or 'empty'})")
        self.data = data
        self.pos = _HEADER
        self.type_name = type_name

    def _need(self, n: int) -> None:
        if self.pos + n > len(self.data):
            raise CdrError(f"{self.type_name}: payload of {len(self.data)} bytes ends at "
                           f"byte {self.pos} (needs {n} more)")

    def align(self, size: int) -> None:
        self.pos += (-(self.pos - _HEADER)) % size

    def u32(self) -> int:
        self.align(4)
        self._need(4)
        (value,) = struct.unpack_from("<I", self.data, self.pos)
        self.pos += 4
        return value

    def i32(self) -> int:
        self.align(4)
        self._need(4)
        (value,) = struct.unpack_from("<i", self.data, self.pos)
        self.pos += 4
        return value

    def string(self) -> str:
        n = self.u32()
        if n == 0:
            return ""
        self._need(n)
        raw = bytes(self.data[self.pos:self.pos + n - 1])
        self.pos += n
        try:
            return raw.decode("utf-8")
        except UnicodeDecodeError:
            raise CdrError(f"{self.type_name}: a string is not UTF-8") from None

    def doubles(self, count: int | None = None) -> NDArray[np.float64]:
        if count is None:
            count = self.u32()
        if count == 0:
            return np.zeros(0)
        self.align(8)
        self._need(8 * count)
        out = np.frombuffer(self.data, dtype="<f8", count=count, offset=self.pos)
        self.pos += 8 * count
        return out.astype(float)

    def stamp(self) -> int:
        sec = self.i32()
        nsec = self.u32()
        return sec * 1_000_000_000 + nsec

    def end(self) -> None:
        tail = bytes(self.data[self.pos:])
        if len(tail) < 4 and (self.pos + len(tail)) % 4 == 0 and not any(tail):
            return  # the transport's padding to a multiple of 4 bytes
        if self.pos != len(self.data):
            raise CdrError(f"{self.type_name}: {len(self.data) - self.pos} bytes after the "
                           f"last field")


# -- single messages ------------------------------------------------------------------------
@functools.lru_cache(maxsize=64)
def _names_block(frame_id: str, names: tuple[str, ...]) -> bytes:
    """A JointState's bytes from its frame_id to the end of its names (stamp-free)."""
    w = _Writer()
    w.header(0, frame_id)
    w.u32(len(names))
    for name in names:
        w.string(name)
    return bytes(w.buf[_HEADER + 8:])


def encode_joint_state(stamp_ns: int, names: Sequence[str], position: ArrayLike,
                       velocity: ArrayLike = (), effort: ArrayLike = (),
                       frame_id: str = "") -> bytes:
    """
    sensor_msgs/msg/JointState.

    Parameters
    ----------
    stamp_ns : int
        Header stamp [ns].
    names : sequence of str
    position, velocity, effort : array_like of float
        In the units of each joint (this package: SI).
    frame_id : str
    """
    sec, nsec = _split_stamp(stamp_ns)
    w = _Writer()
    w.buf += struct.pack("<iI", sec, nsec) + _names_block(frame_id, tuple(names))
    for values in (position, velocity, effort):
        w.doubles(np.asarray(values, dtype=float).ravel(), sequence=True)
    return w.payload()


def _imu(w: _Writer, stamp_ns: int, frame_id: str, orientation: ArrayLike,
         angular_velocity: ArrayLike, linear_acceleration: ArrayLike,
         covariances: Sequence[ArrayLike] | None) -> dict[str, int]:
    cov = [np.zeros(9)] * 3 if covariances is None else [np.asarray(c, float) for c in
                                                         covariances]
    offsets = {"stamp": w.header(stamp_ns, frame_id)}
    offsets["orientation"] = w.doubles(np.asarray(orientation, float), sequence=False)
    w.doubles(cov[0], sequence=False)
    offsets["angular_velocity"] = w.doubles(np.asarray(angular_velocity, float),
                                            sequence=False)
    w.doubles(cov[1], sequence=False)
    offsets["linear_acceleration"] = w.doubles(np.asarray(linear_acceleration, float),
                                               sequence=False)
    w.doubles(cov[2], sequence=False)
    return offsets


def encode_imu(stamp_ns: int, frame_id: str, orientation: ArrayLike,
               angular_velocity: ArrayLike, linear_acceleration: ArrayLike,
               covariances: Sequence[ArrayLike] | None = None) -> bytes:
    """
    sensor_msgs/msg/Imu.

    Parameters
    ----------
    orientation : (4,) array_like
        Quaternion [x, y, z, w].
    angular_velocity : (3,) array_like [rad/s]
    linear_acceleration : (3,) array_like [m/s^2]
    covariances : three (9,) array_like, optional
        Orientation, angular velocity and linear acceleration covariances (zeros:
        unknown).
    """
    w = _Writer()
    _imu(w, stamp_ns, frame_id, orientation, angular_velocity, linear_acceleration,
         covariances)
    return w.payload()


def encode_vector_pair(stamp_ns: int, frame_id: str, first: ArrayLike, second: ArrayLike
                       ) -> bytes:
    """
    geometry_msgs/msg/AccelStamped (linear, angular) or WrenchStamped (force, torque).

    Both are a std_msgs/Header followed by two geometry_msgs/Vector3 (3 float64 each).
    """
    w = _Writer()
    w.header(stamp_ns, frame_id)
    w.doubles(np.asarray(first, float).reshape(3), sequence=False)
    w.doubles(np.asarray(second, float).reshape(3), sequence=False)
    return w.payload()


def encode_string(text: str) -> bytes:
    """std_msgs/msg/String."""
    w = _Writer()
    w.string(text)
    return w.payload()


def encode_clock(stamp_ns: int) -> bytes:
    """rosgraph_msgs/msg/Clock."""
    w = _Writer()
    sec, nsec = _split_stamp(stamp_ns)
    w.i32(sec)
    w.u32(nsec)
    return w.payload()


def encode_float64_multi_array(labels: Sequence[tuple[str, int, int]], data: ArrayLike,
                               data_offset: int = 0) -> bytes:
    """std_msgs/msg/Float64MultiArray; ``labels`` are (label, size, stride) per dimension."""
    w = _Writer()
    w.u32(len(labels))
    for label, size, stride in labels:
        w.string(label)
        w.u32(size)
        w.u32(stride)
    w.u32(data_offset)
    w.doubles(np.asarray(data, float).ravel(), sequence=True)
    return w.payload()


# -- batches of one layout --------------------------------------------------------------------
#: a field of a payload template: byte offset and numpy dtype description
_Slot = tuple[int, Any]


def _template(buf: bytes, fields: dict[str, _Slot]) -> tuple[bytes, np.dtype]:
    """A structured dtype over one payload: name -> (offset, format)."""
    dtype = np.dtype({"names": list(fields), "formats": [f for _, f in fields.values()],
                      "offsets": [o for o, _ in fields.values()], "itemsize": len(buf)})
    return buf, dtype


def _fill(template: bytes, dtype: np.dtype, n: int) -> NDArray:
    # A bytearray, not .copy(): numpy copies only the fields of a structured array and
    # would leave the padding bytes between them uninitialised.
    return np.frombuffer(bytearray(template * n), dtype=dtype)


def _one(template: bytes, dtype: np.dtype, stamp_ns: int, values: dict[str, Any]) -> bytes:
    """One payload of a template, by struct: what _fill and _split give for n = 1, faster."""
    buf, fields = bytearray(template), dtype.fields
    assert fields is not None
    sec, nsec = _split_stamp(int(stamp_ns))
    struct.pack_into("<iI", buf, fields["sec"][1], sec, nsec)
    for key, value in values.items():
        flat = np.asarray(value, dtype=float).ravel().tolist()
        field, offset = fields[key][:2]
        if len(flat) != field.shape[0]:
            raise ValueError(f"{key}: {len(flat)} values for {field.shape[0]}")
        struct.pack_into(f"<{len(flat)}d", buf, offset, *flat)
    return bytes(buf)


def _split(records: NDArray, size: int) -> list[bytes]:
    blob = records.tobytes()
    return [blob[i:i + size] for i in range(0, len(blob), size)]


def _stamps(stamps_ns: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    s = np.asarray(stamps_ns, dtype=np.int64)
    sec = s // 1_000_000_000
    if len(s) <= 64:  # a few stamps: Python's min and max of a list, a fifth of numpy's cost
        values = sec.tolist() or [0]
        low, high = min(values), max(values)
    else:
        low, high = sec.min(), sec.max()
    if low < _SEC_MIN or high > _SEC_MAX:
        raise CdrError(f"a stamp is outside builtin_interfaces/Time (int32 seconds, "
                       f"{_SEC_MIN} to {_SEC_MAX} s)")
    return sec, s % 1_000_000_000


class JointStateBatch:
    """
    Many sensor_msgs/JointState payloads with the same names and array lengths.

    The payload of sample k equals ``encode_joint_state(stamps[k], names, position[k],
    velocity[k], effort[k])`` byte for byte.

    Parameters
    ----------
    names : sequence of str
    widths : (int, int, int)
        Lengths of position, velocity and effort (0: empty).
    """

    def __init__(self, names: Sequence[str], widths: tuple[int, int, int],
                 frame_id: str = "") -> None:
        self.names = list(names)
        self.widths = widths
        w = _Writer()
        stamp = w.header(0, frame_id)
        w.u32(len(self.names))
        for name in self.names:
            w.string(name)
        fields: dict[str, _Slot] = {"sec": (stamp, "<i4"), "nsec": (stamp + 4, "<u4")}
        for key, width in zip(("position", "velocity", "effort"), widths):
            offset = w.doubles(np.zeros(width), sequence=True)
            if width:
                fields[key] = (offset, ("<f8", (width,)))
        self.template, self.dtype = _template(w.payload(), fields)
        self.size = len(self.template)

    def encode(self, stamps_ns: ArrayLike, position: ArrayLike | None = None,
               velocity: ArrayLike | None = None, effort: ArrayLike | None = None
               ) -> list[bytes]:
        """Payloads for stamps (n,) [ns] and arrays (n, width) each."""
        if np.shape(stamps_ns) == (1,):
            return [_one(self.template, self.dtype, np.asarray(stamps_ns).item(), {
                key: values for key, values, width in zip(
                    ("position", "velocity", "effort"), (position, velocity, effort),
                    self.widths) if width})]
        sec, nsec = _stamps(stamps_ns)
        rec = _fill(self.template, self.dtype, len(sec))
        rec["sec"], rec["nsec"] = sec, nsec
        for key, values, width in zip(("position", "velocity", "effort"),
                                      (position, velocity, effort), self.widths):
            if width:
                rec[key] = np.asarray(values, dtype=float).reshape(len(sec), width)
        return _split(rec, self.size)

    def decode(self, payloads: list[bytes]) -> tuple[NDArray[np.int64], dict[str, NDArray]]:
        """
        Stamps (n,) [ns] and arrays {"position": (n, width), ...} of these payloads.

        Raises :class:`CdrError` for one that differs (length or names).
        """
        return _decode_batch(self, payloads, ("position", "velocity", "effort"))


def _decode_batch(batch, payloads: list[bytes], keys: tuple[str, ...]
                  ) -> tuple[NDArray[np.int64], dict[str, NDArray]]:
    """Decode payloads of one template; every byte outside the fields must match it."""
    bad = next((k for k, d in enumerate(payloads) if len(d) != batch.size), None)
    if bad is not None:
        raise CdrError(f"message {bad}: {len(payloads[bad])} bytes, not the {batch.size} "
                       f"bytes of the expected layout")
    raw = np.frombuffer(b"".join(payloads), dtype=np.uint8).reshape(len(payloads),
                                                                    batch.size)
    fixed = np.ones(batch.size, dtype=bool)
    for dtype, offset in (v[:2] for v in batch.dtype.fields.values()):
        fixed[offset:offset + dtype.itemsize] = False
    template = np.frombuffer(batch.template, dtype=np.uint8)
    differs = np.any(raw[:, fixed] != template[fixed], axis=1)
    if differs.any():
        raise CdrError(f"message {int(np.argmax(differs))}: names, frame or array lengths "
                       f"differ from the expected layout")
    rec = raw.reshape(-1).view(batch.dtype)
    stamps = rec["sec"].astype(np.int64) * 1_000_000_000 + rec["nsec"].astype(np.int64)
    return stamps, {k: np.array(rec[k]) for k in keys if k in batch.dtype.fields}


class ImuBatch:
    """Many sensor_msgs/Imu payloads of one frame (zero covariances)."""

    def __init__(self, frame_id: str) -> None:
        w = _Writer()
        offsets = _imu(w, 0, frame_id, np.zeros(4), np.zeros(3), np.zeros(3), None)
        fields = {"sec": (offsets["stamp"], "<i4"), "nsec": (offsets["stamp"] + 4, "<u4"),
                  "orientation": (offsets["orientation"], ("<f8", (4,))),
                  "angular_velocity": (offsets["angular_velocity"], ("<f8", (3,))),
                  "linear_acceleration": (offsets["linear_acceleration"], ("<f8", (3,)))}
        self.template, self.dtype = _template(w.payload(), fields)
        self.size = len(self.template)

    def encode(self, stamps_ns: ArrayLike, orientation: ArrayLike, angular_velocity: ArrayLike,
               linear_acceleration: ArrayLike) -> list[bytes]:
        """Payloads for stamps (n,) [ns], quaternions (n, 4), rates and accelerations (n, 3)."""
        if np.shape(stamps_ns) == (1,):
            return [_one(self.template, self.dtype, np.asarray(stamps_ns).item(), {
                "orientation": orientation, "angular_velocity": angular_velocity,
                "linear_acceleration": linear_acceleration})]
        sec, nsec = _stamps(stamps_ns)
        rec = _fill(self.template, self.dtype, len(sec))
        rec["sec"], rec["nsec"] = sec, nsec
        rec["orientation"] = orientation
        rec["angular_velocity"] = angular_velocity
        rec["linear_acceleration"] = linear_acceleration
        return _split(rec, self.size)

    def decode(self, payloads: list[bytes]) -> tuple[NDArray[np.int64], dict[str, NDArray]]:
        """Stamps (n,) [ns] and the quaternion, rate and acceleration arrays."""
        return _decode_batch(self, payloads, ("orientation", "angular_velocity",
                                              "linear_acceleration"))


class VectorPairBatch:
    """Many AccelStamped or WrenchStamped payloads of one frame (:func:`encode_vector_pair`)."""

    def __init__(self, frame_id: str) -> None:
        w = _Writer()
        stamp = w.header(0, frame_id)
        first = w.doubles(np.zeros(3), sequence=False)
        second = w.doubles(np.zeros(3), sequence=False)
        fields = {"sec": (stamp, "<i4"), "nsec": (stamp + 4, "<u4"),
                  "first": (first, ("<f8", (3,))), "second": (second, ("<f8", (3,)))}
        self.template, self.dtype = _template(w.payload(), fields)
        self.size = len(self.template)

    def encode(self, stamps_ns: ArrayLike, first: ArrayLike, second: ArrayLike) -> list[bytes]:
        """Payloads for stamps (n,) [ns] and the two vectors (n, 3) each."""
        if np.shape(stamps_ns) == (1,):
            return [_one(self.template, self.dtype, np.asarray(stamps_ns).item(),
                         {"first": first, "second": second})]
        sec, nsec = _stamps(stamps_ns)
        rec = _fill(self.template, self.dtype, len(sec))
        rec["sec"], rec["nsec"] = sec, nsec
        rec["first"], rec["second"] = first, second
        return _split(rec, self.size)

    def decode(self, payloads: list[bytes]) -> tuple[NDArray[np.int64], dict[str, NDArray]]:
        """Stamps (n,) [ns] and {"first": (n, 3), "second": (n, 3)}."""
        return _decode_batch(self, payloads, ("first", "second"))


# -- decoding ---------------------------------------------------------------------------------
class JointStateData(NamedTuple):
    """A decoded JointState: stamp [ns], names and the three arrays."""

    stamp_ns: int
    frame_id: str
    names: list[str]
    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    effort: NDArray[np.float64]


class ImuData(NamedTuple):
    """A decoded Imu: stamp [ns], frame, quaternion (4,), rate (3,), acceleration (3,)."""

    stamp_ns: int
    frame_id: str
    orientation: NDArray[np.float64]
    angular_velocity: NDArray[np.float64]
    linear_acceleration: NDArray[np.float64]


def decode_joint_state(data: bytes) -> JointStateData:
    """Decode a sensor_msgs/msg/JointState payload."""
    r = _Reader(data, "sensor_msgs/msg/JointState")
    stamp = r.stamp()
    frame = r.string()
    count = r.u32()
    if count > len(data):
        raise CdrError(f"sensor_msgs/msg/JointState: {count} names in {len(data)} bytes")
    names = [r.string() for _ in range(count)]
    arrays = [r.doubles() for _ in range(3)]
    r.end()
    return JointStateData(stamp, frame, names, *arrays)


class JointStateDecoder:
    """
    :func:`decode_joint_state` for a stream whose frame id and names repeat.

    The bytes from the frame id to the last name are compared with the previous
    payload's; when they match only the stamp and the three arrays are read (a stream
    of 36 names decodes about ten times faster), otherwise the payload is decoded in
    full and its layout remembered.  The result is always that of
    :func:`decode_joint_state`; any payload it refuses is refused here too.
    """

    _TYPE = "sensor_msgs/msg/JointState"

    def __init__(self) -> None:
        self._block = b""
        self._end = 0
        self._frame = ""
        self._names: list[str] = []

    def __call__(self, data: bytes) -> JointStateData:
        start = _HEADER + 8  # after the encapsulation and the stamp
        r = _Reader(data, self._TYPE)
        stamp = r.stamp()
        if not (self._end and data[start:self._end] == self._block):
            frame = r.string()
            count = r.u32()
            if count > len(data):
                raise CdrError(f"{self._TYPE}: {count} names in {len(data)} bytes")
            names = [r.string() for _ in range(count)]
            self._block, self._end = bytes(data[start:r.pos]), r.pos
            self._frame, self._names = frame, names
        r.pos = self._end
        arrays = [r.doubles() for _ in range(3)]
        r.end()
        return JointStateData(stamp, self._frame, list(self._names), *arrays)


def decode_imu(data: bytes) -> ImuData:
    """Decode a sensor_msgs/msg/Imu payload."""
    r = _Reader(data, "sensor_msgs/msg/Imu")
    stamp = r.stamp()
    frame = r.string()
    q = r.doubles(4)
    r.doubles(9)
    gyro = r.doubles(3)
    r.doubles(9)
    acc = r.doubles(3)
    r.doubles(9)
    r.end()
    return ImuData(stamp, frame, q, gyro, acc)


def decode_vector_pair(data: bytes, type_name: str = "geometry_msgs/msg/AccelStamped"
                       ) -> tuple[int, str, NDArray[np.float64], NDArray[np.float64]]:
    """Decode AccelStamped or WrenchStamped: (stamp [ns], frame, first (3,), second (3,))."""
    r = _Reader(data, type_name)
    stamp = r.stamp()
    frame = r.string()
    first, second = r.doubles(3), r.doubles(3)
    r.end()
    return stamp, frame, first, second


def decode_string(data: bytes) -> str:
    """Decode a std_msgs/msg/String payload."""
    r = _Reader(data, "std_msgs/msg/String")
    text = r.string()
    r.end()
    return text


def decode_clock(data: bytes) -> int:
    """Decode a rosgraph_msgs/msg/Clock payload; returns the time [ns]."""
    r = _Reader(data, "rosgraph_msgs/msg/Clock")
    stamp = r.stamp()
    r.end()
    return stamp


def decode_float64_multi_array(data: bytes) -> tuple[list[tuple[str, int, int]],
                                                     NDArray[np.float64]]:
    """Decode std_msgs/msg/Float64MultiArray: ([(label, size, stride)], data)."""
    r = _Reader(data, "std_msgs/msg/Float64MultiArray")
    dims = []
    for _ in range(r.u32()):
        label = r.string()
        dims.append((label, r.u32(), r.u32()))
    r.u32()  # data_offset
    values = r.doubles()
    r.end()
    return dims, values


def decode_stamp(data: bytes) -> int:
    """The header stamp [ns] of any message that starts with a std_msgs/Header."""
    return _Reader(data, "std_msgs/Header").stamp()
