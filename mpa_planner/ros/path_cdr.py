"""
A ``nav_msgs/Path`` as serialized CDR bytes, written by numpy.

The plan topic is published without rclpy's per-pose conversion. rclpy converts a message to C
field by field under the interpreter lock: for a warehouse path of ~1200 poses that is 14-24 ms
in which no other callback of the node runs (a goal waits to be accepted). ``Publisher.publish``
also takes serialized bytes (``publish_raw``, no conversion); :func:`path_cdr` writes them for a
path of poses in one frame, in the little-endian CDR (XCDR1) that ROS 2's DDS middlewares use for
``nav_msgs/Path``: the 4-byte encapsulation header, then the fields with each aligned to its size
(at most 8) from the payload's start. The node's tests check that rclpy deserializes these bytes
into the same message that :func:`path_to_msg` builds.
"""

from __future__ import annotations

import numpy as np

__all__ = ["path_cdr"]

#: the encapsulation header of little-endian plain CDR (XCDR1)
CDR_LE = b"\x00\x01\x00\x00"


def _align(offset: int, size: int) -> int:
    return -(-offset // size) * size


def path_cdr(xy: np.ndarray, qz: np.ndarray, qw: np.ndarray, frame_id: str, sec: int,
             nanosec: int) -> bytes:
    """
    Serialize a ``nav_msgs/Path``: poses at ``xy`` ``(K, 2)`` m, quaternions ``(0, 0, qz, qw)``.

    Every pose and the path are stamped ``sec``, ``nanosec`` in ``frame_id``; positions have
    ``z = 0``.
    """
    xy = np.asarray(xy, float).reshape(-1, 2)
    k = len(xy)
    frame = frame_id.encode("utf-8") + b"\x00"
    head = (np.array([sec], dtype="<i4").tobytes()  # the stamp (sec int32, nanosec uint32)
            + np.array([nanosec, len(frame)], dtype="<u4").tobytes() + frame)
    # payload offsets: the path's header, the poses' count, then each pose's header and pose
    count_at = _align(len(head), 4)
    first = count_at + 4
    rest = _record(8, len(head))  # every later pose starts 8-aligned (after 7 doubles)
    out = bytearray(len(CDR_LE) + first + (_record(first, len(head)) + (k - 1) * rest if k else 0))
    out[:4] = CDR_LE
    body = memoryview(out)[4:]
    body[:len(head)] = head
    body[count_at:count_at + 4] = np.array([k], dtype="<u4").tobytes()
    if not k:
        return bytes(out)
    doubles = np.zeros((k, 7))
    doubles[:, :2] = xy
    doubles[:, 5] = qz
    doubles[:, 6] = qw
    _pose(body, first, head, doubles[0])
    start = first + _record(first, len(head))
    if k > 1:
        recs = np.frombuffer(out, np.uint8, count=(k - 1) * rest, offset=4 + start)
        recs = recs.reshape(k - 1, rest)
        recs[:, :len(head)] = np.frombuffer(head, np.uint8)
        at = _align(8 + len(head), 8) - 8  # the doubles within a record that starts 8-aligned
        recs[:, at:at + 56] = doubles[1:].astype("<f8").view(np.uint8).reshape(k - 1, 56)
    return bytes(out)


def _record(start: int, head_len: int) -> int:
    """Bytes of one pose record (header, padding, 7 doubles) that starts at payload ``start``."""
    return _align(start + head_len, 8) + 56 - start


def _pose(body, start: int, head: bytes, doubles: np.ndarray) -> None:
    body[start:start + len(head)] = head
    at = _align(start + len(head), 8)
    body[at:at + 56] = doubles.astype("<f8").tobytes()
