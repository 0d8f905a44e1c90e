"""CDR (XCDR1, little-endian) encoding of the few fixed ROS 2 message types gimbalkit speaks.

The layout is the one rmw_zenoh's Fast-CDR typesupport produces (OMG DDS-XTypes 1.3
§7.4.3 "XCDR version 1"): a 4-byte encapsulation header ``00 01 00 00`` (CDR,
little-endian), then the members in declaration order, each primitive aligned to its own
size *relative to the first byte after the header*; strings as a uint32 length that counts
the terminating NUL, the bytes and the NUL; fixed arrays with no length; sequences as a
uint32 count then the elements (no element padding when the count is 0).

Message definitions: ros2/common_interfaces (``std_msgs/msg/Header.msg``,
``sensor_msgs/msg/Imu.msg``, ``MagneticField.msg``, ``JointState.msg``,
``geometry_msgs/msg/*Stamped.msg``, ``std_msgs/msg/String.msg``) and ros2/geometry2
(``tf2_msgs/msg/TFMessage.msg``). Units are the messages': rad/s, m/s², tesla, rad, m.
Times are integer nanoseconds since the Unix epoch, split into ``(sec, nanosec)``.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass

from gimbalkit.errors import ProtocolError

#: Encapsulation header of little-endian plain CDR.
HEADER_LE = b"\x00\x01\x00\x00"
#: REP-145: a covariance whose first element is -1 means "this field is not provided".
UNKNOWN_COVARIANCE = (-1.0,) + (0.0,) * 8
#: A covariance of zeros: "unknown" (REP-145 keeps -1 for "not provided").
ZERO_COVARIANCE = (0.0,) * 9

_F64 = struct.Struct("<d")
_U32 = struct.Struct("<I")
_I32 = struct.Struct("<i")


class CdrError(ProtocolError):
    """A CDR payload is malformed or of the wrong type; the message says where."""


def split_stamp(t_ns: int) -> tuple[int, int]:
    """``(sec, nanosec)`` of a time in integer nanoseconds (``builtin_interfaces/Time``)."""
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    return sec, nsec


class CdrWriter:
    """Appends CDR members to a buffer that starts with the LE encapsulation header."""

    def __init__(self) -> None:
        self.buf = bytearray(HEADER_LE)

    def _align(self, n: int) -> None:
        pad = (-(len(self.buf) - 4)) % n
        if pad:
            self.buf += b"\x00" * pad

    def u32(self, v: int) -> None:
        """A uint32."""
        self._align(4)
        self.buf += _U32.pack(v)

    def i32(self, v: int) -> None:
        """An int32."""
        self._align(4)
        self.buf += _I32.pack(v)

    def f64s(self, values: Sequence[float]) -> None:
        """float64 values back to back (a fixed array, or consecutive members)."""
        if values:
            self._align(8)
            self.buf += struct.pack(f"<{len(values)}d", *values)

    def string(self, s: str) -> None:
        """A string: uint32 length with the NUL, the UTF-8 bytes, NUL."""
        b = s.encode("utf-8")
        self.u32(len(b) + 1)
        self.buf += b + b"\x00"

    def header(self, t_ns: int, frame_id: str) -> None:
        """``std_msgs/Header``: stamp (int32 sec, uint32 nanosec), frame_id."""
        sec, nsec = split_stamp(t_ns)
        self.i32(sec)
        self.u32(nsec)
        self.string(frame_id)

    def f64_sequence(self, values: Sequence[float]) -> None:
        """A ``float64[]``: uint32 count, then the values (aligned to 8 when non-empty)."""
        self.u32(len(values))
        self.f64s(tuple(float(v) for v in values))

    def bytes(self) -> bytes:
        """The encoded message, header included."""
        return bytes(self.buf)


class CdrReader:
    """Reads CDR members from a payload (its header checked; LE and BE both accepted)."""

    def __init__(self, data: bytes, what: str):
        data = bytes(data)
        if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
            raise CdrError(f"{what}: not a CDR payload (header {data[:4].hex(' ')!r})")
        self.data = data
        self.what = what
        self.pos = 4
        self.order = "<" if data[1] == 1 else ">"

    def _take(self, align: int, n: int) -> bytes:
        self.pos += (-(self.pos - 4)) % align
        end = self.pos + n
        if end > len(self.data):
            raise CdrError(f"{self.what}: payload ends at byte {len(self.data)}, needed {end}")
        out = self.data[self.pos : end]
        self.pos = end
        return out

    def u32(self) -> int:
        """A uint32."""
        return struct.unpack(self.order + "I", self._take(4, 4))[0]

    def i32(self) -> int:
        """An int32."""
        return struct.unpack(self.order + "i", self._take(4, 4))[0]

    def f64s(self, n: int) -> tuple[float, ...]:
        """``n`` consecutive float64 values."""
        if n == 0:
            return ()
        return struct.unpack(f"{self.order}{n}d", self._take(8, 8 * n))

    def string(self) -> str:
        """A string (length with the NUL)."""
        n = self.u32()
        if n == 0:
            return ""
        raw = self._take(1, n)
        if raw[-1] != 0:
            raise CdrError(f"{self.what}: string at byte {self.pos - n} is not NUL-terminated")
        try:
            return raw[:-1].decode("utf-8")
        except UnicodeDecodeError:
            raise CdrError(f"{self.what}: string at byte {self.pos - n} is not UTF-8") from None

    def header(self) -> tuple[int, str]:
        """``std_msgs/Header`` as (stamp in ns, frame_id)."""
        sec = self.i32()
        nsec = self.u32()
        return sec * 1_000_000_000 + nsec, self.string()

    def f64_sequence(self) -> tuple[float, ...]:
        """A ``float64[]``."""
        return self.f64s(self.u32())

    def done(self) -> None:
        """Check that only alignment padding (< 4 bytes) is left."""
        if len(self.data) - self.pos > 3:
            raise CdrError(f"{self.what}: {len(self.data) - self.pos} bytes left over after the message")


def _cov(c, what: str) -> tuple[float, ...]:
    c = tuple(float(v) for v in c)
    if len(c) != 9:
        raise ValueError(f"{what} covariance needs 9 values (3x3 row-major), got {len(c)}")
    return c


# ------------------------------------------------------------------ message values ---


@dataclass(frozen=True)
class Imu:
    """``sensor_msgs/msg/Imu``.

    Attributes
    ----------
    stamp_ns : int
        Header stamp, ns since the Unix epoch.
    frame_id : str
    orientation : tuple of 4 floats
        ``(x, y, z, w)`` as ROS orders them (gimbalkit's quaternions are ``[w, x, y, z]``).
    orientation_covariance, angular_velocity_covariance, linear_acceleration_covariance : tuple of 9
        Row-major 3x3, rad², (rad/s)², (m/s²)²; first element -1 = not provided (REP-145).
    angular_velocity : tuple of 3 floats
        rad/s.
    linear_acceleration : tuple of 3 floats
        m/s².
    """

    stamp_ns: int
    frame_id: str
    orientation: tuple
    orientation_covariance: tuple
    angular_velocity: tuple
    angular_velocity_covariance: tuple
    linear_acceleration: tuple
    linear_acceleration_covariance: tuple


@dataclass(frozen=True)
class MagneticField:
    """``sensor_msgs/msg/MagneticField``: field (tesla) and its covariance (T²)."""

    stamp_ns: int
    frame_id: str
    magnetic_field: tuple
    magnetic_field_covariance: tuple = ZERO_COVARIANCE


@dataclass(frozen=True)
class JointState:
    """``sensor_msgs/msg/JointState``: names, positions (rad), velocities (rad/s), efforts."""

    stamp_ns: int
    frame_id: str
    name: tuple
    position: tuple = ()
    velocity: tuple = ()
    effort: tuple = ()


@dataclass(frozen=True)
class Transform:
    """One ``geometry_msgs/msg/TransformStamped``: parent → child, translation (m), rotation (x, y, z, w)."""

    stamp_ns: int
    frame_id: str
    child_frame_id: str
    translation: tuple
    rotation: tuple


@dataclass(frozen=True)
class Stamped3:
    """``geometry_msgs/msg/PointStamped`` (m) or ``Vector3Stamped``: header and x, y, z."""

    stamp_ns: int
    frame_id: str
    xyz: tuple


@dataclass(frozen=True)
class QuaternionStamped:
    """``geometry_msgs/msg/QuaternionStamped``: header and ``(x, y, z, w)``."""

    stamp_ns: int
    frame_id: str
    xyzw: tuple


def _n(v, n: int, what: str) -> tuple[float, ...]:
    t = tuple(float(c) for c in v)
    if len(t) != n:
        raise ValueError(f"{what} needs {n} values, got {len(t)}")
    return t


def encode_imu(m: Imu) -> bytes:
    """CDR bytes (with the encapsulation header) of a ``sensor_msgs/msg/Imu``."""
    w = CdrWriter()
    w.header(m.stamp_ns, m.frame_id)
    w.f64s(
        _n(m.orientation, 4, "orientation")
        + _cov(m.orientation_covariance, "orientation")
        + _n(m.angular_velocity, 3, "angular_velocity")
        + _cov(m.angular_velocity_covariance, "angular_velocity")
        + _n(m.linear_acceleration, 3, "linear_acceleration")
        + _cov(m.linear_acceleration_covariance, "linear_acceleration")
    )
    return w.bytes()


def decode_imu(data: bytes) -> Imu:
    """A ``sensor_msgs/msg/Imu`` from CDR bytes; CdrError when malformed."""
    r = CdrReader(data, "sensor_msgs/msg/Imu")
    stamp, frame = r.header()
    v = r.f64s(4 + 9 + 3 + 9 + 3 + 9)
    r.done()
    return Imu(stamp, frame, v[0:4], v[4:13], v[13:16], v[16:25], v[25:28], v[28:37])


def encode_magnetic_field(m: MagneticField) -> bytes:
    """CDR bytes of a ``sensor_msgs/msg/MagneticField`` (field in tesla)."""
    w = CdrWriter()
    w.header(m.stamp_ns, m.frame_id)
    w.f64s(_n(m.magnetic_field, 3, "magnetic_field") + _cov(m.magnetic_field_covariance, "magnetic_field"))
    return w.bytes()


def decode_magnetic_field(data: bytes) -> MagneticField:
    """A ``sensor_msgs/msg/MagneticField`` from CDR bytes."""
    r = CdrReader(data, "sensor_msgs/msg/MagneticField")
    stamp, frame = r.header()
    v = r.f64s(12)
    r.done()
    return MagneticField(stamp, frame, v[0:3], v[3:12])


def encode_joint_state(m: JointState) -> bytes:
    """CDR bytes of a ``sensor_msgs/msg/JointState``."""
    w = CdrWriter()
    w.header(m.stamp_ns, m.frame_id)
    w.u32(len(m.name))
    for name in m.name:
        w.string(name)
    w.f64_sequence(m.position)
    w.f64_sequence(m.velocity)
    w.f64_sequence(m.effort)
    return w.bytes()


def decode_joint_state(data: bytes) -> JointState:
    """A ``sensor_msgs/msg/JointState`` from CDR bytes."""
    r = CdrReader(data, "sensor_msgs/msg/JointState")
    stamp, frame = r.header()
    names = tuple(r.string() for _ in range(r.u32()))
    pos, vel, eff = r.f64_sequence(), r.f64_sequence(), r.f64_sequence()
    r.done()
    return JointState(stamp, frame, names, pos, vel, eff)


def encode_tf(transforms: Sequence[Transform]) -> bytes:
    """CDR bytes of a ``tf2_msgs/msg/TFMessage`` holding ``transforms``."""
    w = CdrWriter()
    w.u32(len(transforms))
    for tr in transforms:
        w.header(tr.stamp_ns, tr.frame_id)
        w.string(tr.child_frame_id)
        w.f64s(_n(tr.translation, 3, "translation") + _n(tr.rotation, 4, "rotation"))
    return w.bytes()


def decode_tf(data: bytes) -> list[Transform]:
    """The transforms of a ``tf2_msgs/msg/TFMessage``."""
    r = CdrReader(data, "tf2_msgs/msg/TFMessage")
    out = []
    for _ in range(r.u32()):
        stamp, frame = r.header()
        child = r.string()
        v = r.f64s(7)
        out.append(Transform(stamp, frame, child, v[0:3], v[3:7]))
    r.done()
    return out


def encode_stamped3(m: Stamped3) -> bytes:
    """CDR bytes of a ``geometry_msgs/msg/PointStamped`` or ``Vector3Stamped`` (same layout)."""
    w = CdrWriter()
    w.header(m.stamp_ns, m.frame_id)
    w.f64s(_n(m.xyz, 3, "point/vector"))
    return w.bytes()


def decode_stamped3(data: bytes, what: str = "geometry_msgs/msg/PointStamped") -> Stamped3:
    """A ``PointStamped`` / ``Vector3Stamped`` from CDR bytes."""
    r = CdrReader(data, what)
    stamp, frame = r.header()
    v = r.f64s(3)
    r.done()
    return Stamped3(stamp, frame, v)


def encode_quaternion_stamped(m: QuaternionStamped) -> bytes:
    """CDR bytes of a ``geometry_msgs/msg/QuaternionStamped``."""
    w = CdrWriter()
    w.header(m.stamp_ns, m.frame_id)
    w.f64s(_n(m.xyzw, 4, "quaternion"))
    return w.bytes()


def decode_quaternion_stamped(data: bytes) -> QuaternionStamped:
    """A ``geometry_msgs/msg/QuaternionStamped`` from CDR bytes."""
    r = CdrReader(data, "geometry_msgs/msg/QuaternionStamped")
    stamp, frame = r.header()
    v = r.f64s(4)
    r.done()
    return QuaternionStamped(stamp, frame, v)


def encode_float64(value: float) -> bytes:
    """CDR bytes of a ``std_msgs/msg/Float64``."""
    w = CdrWriter()
    w.f64s((float(value),))
    return w.bytes()


def decode_float64(data: bytes) -> float:
    """The value of a ``std_msgs/msg/Float64``."""
    r = CdrReader(data, "std_msgs/msg/Float64")
    v = r.f64s(1)[0]
    r.done()
    return v


def encode_string(text: str) -> bytes:
    """CDR bytes of a ``std_msgs/msg/String``."""
    w = CdrWriter()
    w.string(text)
    return w.bytes()


def decode_string(data: bytes) -> str:
    """The text of a ``std_msgs/msg/String``."""
    r = CdrReader(data, "std_msgs/msg/String")
    s = r.string()
    r.done()
    return s


__all__ = [
    "CdrError",
    "CdrReader",
    "CdrWriter",
    "HEADER_LE",
    "Imu",
    "JointState",
    "MagneticField",
    "QuaternionStamped",
    "Stamped3",
    "Transform",
    "UNKNOWN_COVARIANCE",
    "ZERO_COVARIANCE",
    "decode_float64",
    "decode_imu",
    "decode_joint_state",
    "decode_magnetic_field",
    "decode_quaternion_stamped",
    "decode_stamped3",
    "decode_string",
    "decode_tf",
    "encode_float64",
    "encode_imu",
    "encode_joint_state",
    "encode_magnetic_field",
    "encode_quaternion_stamped",
    "encode_stamped3",
    "encode_string",
    "encode_tf",
    "split_stamp",
]
