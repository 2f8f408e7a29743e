"""Conversions between ROS 2 messages and lanempc values (no rclpy needed).

The functions read messages by field name, so they take ``rclpy`` messages
(``sensor_msgs.msg.Image``) and the dataclasses of ``rosbags`` alike.

Steering conventions of ``geometry_msgs/Twist`` (REP 103/105: x forward,
z up, counter-clockwise positive, so left-positive as everywhere in lanempc):

- ``"yaw_rate"`` (the standard, default): ``angular.z`` is the yaw rate of a
  kinematic bicycle, ``v tan(delta) / L`` (rad/s) with ``v = linear.x`` and
  ``L`` the wheelbase. A base controller recovers the steering angle as
  ``atan(L angular.z / linear.x)``; at ``linear.x = 0`` the yaw rate is 0
  and the steering angle cannot be carried.
- ``"steering_angle"`` (the original authors' ``mpc_control_node``):
  ``angular.z`` is the front-wheel steering angle ``delta`` itself (rad).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from lanempc import LanempcError
from lanempc.lane import Camera

CONVENTIONS = ("yaw_rate", "steering_angle")

# sensor_msgs/Image encodings this module reads: channels and their order.
_ENCODINGS = {
    "bgr8": (3, "bgr"),
    "rgb8": (3, "rgb"),
    "bgra8": (4, "bgr"),
    "rgba8": (4, "rgb"),
    "mono8": (1, "gray"),
    "8uc1": (1, "gray"),
    "8uc3": (3, "bgr"),
}


def check_convention(convention: str) -> str:
    """``convention`` if it is one of :data:`CONVENTIONS`, else ``LanempcError``."""
    if convention not in CONVENTIONS:
        raise LanempcError(
            f"unknown steering convention {convention!r} (known: {', '.join(CONVENTIONS)})"
        )
    return convention


def angular_z(steer: float, speed: float, wheelbase: float, convention: str = "yaw_rate") -> float:
    """``Twist.angular.z`` for the steering angle ``steer`` (rad, left
    positive) at the commanded speed ``speed`` (m/s), wheelbase in m."""
    if check_convention(convention) == "steering_angle":
        return float(steer)
    return float(speed * math.tan(steer) / wheelbase)


def steer_from_twist(
    angular_z: float, speed: float, wheelbase: float, convention: str = "yaw_rate"
) -> float:
    """The steering angle (rad) a ``Twist`` asks for: the inverse of
    :func:`angular_z` (0 under ``"yaw_rate"`` when ``speed`` is 0)."""
    if check_convention(convention) == "steering_angle":
        return float(angular_z)
    if speed == 0.0:
        return 0.0
    return float(math.atan(wheelbase * angular_z / speed))


def image_to_array(msg: Any) -> tuple[npt.NDArray[np.uint8], str]:
    """The pixels of a ``sensor_msgs/Image`` as ``(H, W, 3)`` (colour) or
    ``(H, W)`` (mono) uint8 array, and their order (``"bgr"``, ``"rgb"``,
    ``"gray"``). ``bgr8``/``rgb8`` rows without padding are a view of the
    message buffer (no copy); alpha channels are dropped."""
    enc = str(msg.encoding).lower()
    if enc not in _ENCODINGS:
        raise LanempcError(
            f"image encoding {msg.encoding!r} is not supported (known: {', '.join(_ENCODINGS)})"
        )
    if int(getattr(msg, "is_bigendian", 0)) and enc not in ("bgr8", "rgb8", "mono8", "8uc1"):
        raise LanempcError("big-endian images are not supported")
    ch, order = _ENCODINGS[enc]
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    if h <= 0 or w <= 0 or step < w * ch:
        raise LanempcError(f"image of {w}x{h} px with step {step} is malformed")
    buf = np.frombuffer(msg.data, dtype=np.uint8)
    if buf.size < h * step:
        raise LanempcError(f"image data holds {buf.size} bytes, {h * step} needed")
    rows = buf[: h * step].reshape(h, step)[:, : w * ch]
    img = rows.reshape(h, w, ch)
    if ch == 1:
        return img[:, :, 0], order
    return img[:, :, :3], order


def to_bgr(img: npt.NDArray[np.uint8], order: str) -> npt.NDArray[np.uint8]:
    """A colour image in BGR order (grey replicated to three channels)."""
    if order == "bgr":
        return img
    if order == "rgb":
        return np.ascontiguousarray(img[:, :, ::-1])
    return np.ascontiguousarray(np.repeat(img[:, :, None], 3, axis=2))


def camera_from_info(msg: Any) -> Camera:
    """The :class:`lanempc.lane.Camera` of a ``sensor_msgs/CameraInfo``
    (``k`` row-major 3x3 in px, ``d`` in OpenCV ``plumb_bob`` order
    k1, k2, p1, p2, k3; an empty ``d`` is no distortion)."""
    model = str(msg.distortion_model).lower()
    d = [float(v) for v in msg.d]
    unknown_model = bool(d) and model not in ("plumb_bob", "rational_polynomial")
    if unknown_model or any(v != 0.0 for v in d[5:]):
        raise LanempcError(
            f"distortion model {msg.distortion_model!r} with {len(d)} coefficients is not "
            "supported (plumb_bob: k1, k2, p1, p2, k3; rational_polynomial only with "
            "k4 = k5 = k6 = 0)"
        )
    d = (d + [0.0] * 5)[:5]
    k = np.asarray([float(v) for v in msg.k], dtype=np.float64)
    if k.size != 9:
        raise LanempcError(f"CameraInfo.k must hold 9 numbers, got {k.size}")
    return Camera(k.reshape(3, 3), d, width=int(msg.width), height=int(msg.height))
