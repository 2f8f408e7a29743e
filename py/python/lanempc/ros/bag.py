"""Bag replay: the lane pipeline over the frames of a recorded bag.

Reads ROS 2 bags (sqlite3 or MCAP storage) and ROS 1 ``.bag`` files with
``rosbags`` (pure Python; no ROS installation needed):
``pip install 'lanempc[ros]'`` or ``pip install rosbags``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from lanempc import LanempcError, lane
from lanempc.ros.convert import camera_from_info, image_to_array, to_bgr
from lanempc.ros.core import apply_camera

_IMAGE = "sensor_msgs/msg/Image"
_COMPRESSED = "sensor_msgs/msg/CompressedImage"
_INFO = "sensor_msgs/msg/CameraInfo"


@dataclass
class Replay:
    """The lane estimates of a bag's frames, in bag order.

    ``stamps_ns``: each frame's header stamp (ns; the bag's receive time
    where the header stamp is 0). The arrays are in the vehicle frame (ISO:
    x forward, y left; m, rad, 1/m; left positive); NaN where the lane was
    lost.
    """

    stamps_ns: npt.NDArray[np.int64]
    estimates: list[lane.LaneEstimate] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.estimates)

    @property
    def status(self) -> list[str]:
        """``"ok"``, ``"one_side"`` or ``"lost"`` per frame."""
        return [e.status for e in self.estimates]

    def _col(self, name: str) -> npt.NDArray[np.float64]:
        return np.array([getattr(e, name) for e in self.estimates], dtype=np.float64)

    @property
    def offset(self) -> npt.NDArray[np.float64]:
        """Lateral offset of the lane centre from the vehicle origin, m (left +)."""
        return self._col("offset")

    @property
    def heading(self) -> npt.NDArray[np.float64]:
        """Heading of the lane centre in the vehicle frame, rad (left +)."""
        return self._col("heading")

    @property
    def curvature(self) -> npt.NDArray[np.float64]:
        """Curvature of the lane centre, 1/m (left +)."""
        return self._col("curvature")

    @property
    def lane_width(self) -> npt.NDArray[np.float64]:
        """Lane width, m."""
        return self._col("lane_width")


def _decode_compressed(msg: Any) -> npt.NDArray[np.uint8]:
    try:
        import cv2
    except ImportError as e:
        raise LanempcError(
            "CompressedImage frames need OpenCV to decode: pip install opencv-python-headless"
        ) from e
    img = cv2.imdecode(np.frombuffer(msg.data, dtype=np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise LanempcError(f"cannot decode a CompressedImage of format {msg.format!r}")
    return np.asarray(img, dtype=np.uint8)


def replay(
    bag: str | os.PathLike[str] | Sequence[str | os.PathLike[str]],
    image_topic: str,
    *,
    pipeline: lane.PipelineConfig | lane.LanePipeline | None = None,
    speed: float | Sequence[float] = 0.0,
    camera_info_topic: str | None = None,
    mount: lane.CameraMount | None = None,
    grid: tuple[float, float, float, float, float] | None = None,
    limit: int | None = None,
) -> Replay:
    """Runs the lane pipeline over every frame of ``image_topic`` in ``bag``
    (a ROS 2 bag directory, an ``.mcap``/``.db3`` file's directory, a ROS 1
    ``.bag`` file, or a list of them read as one) and returns the estimates.

    ``pipeline``: a config or a pipeline (default:
    ``PipelineConfig.synthetic_f1tenth()``); a given pipeline is used as it
    is (its tracker state carries over). ``speed``: the car's speed (m/s)
    for the speed-adaptive region of interest, one number or one per frame.
    ``camera_info_topic``: take the camera (undistortion and the metric
    bird's-eye geometry, with ``mount`` and ``grid``; see
    :func:`lanempc.ros.core.apply_camera` for the defaults) from the bag's
    first ``CameraInfo``; a config given as ``pipeline`` is changed
    accordingly. ``limit``:
    stop after that many frames. Frames may be ``sensor_msgs/Image``
    (``bgr8``, ``rgb8``, ``mono8``, ...) or ``sensor_msgs/CompressedImage``
    (decoded with OpenCV).
    """
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError as e:  # pragma: no cover - depends on the install
        raise ImportError("bag replay needs rosbags: pip install 'lanempc[ros]'") from e
    paths = [Path(bag)] if isinstance(bag, (str, os.PathLike)) else [Path(b) for b in bag]
    for p in paths:
        if not p.exists():
            raise LanempcError(f"bag {p} does not exist")
    speeds = None if isinstance(speed, (int, float)) else [float(v) for v in speed]
    with AnyReader(paths, default_typestore=get_typestore(Stores.ROS2_KILTED)) as reader:
        conns = [c for c in reader.connections if c.topic == image_topic]
        if not conns:
            topics = sorted({c.topic for c in reader.connections})
            raise LanempcError(f"no topic {image_topic!r} in the bag (topics: {', '.join(topics)})")
        kinds = {c.msgtype for c in conns}
        if not kinds <= {_IMAGE, _COMPRESSED}:
            raise LanempcError(f"{image_topic!r} carries {', '.join(sorted(kinds))}, not images")
        if isinstance(pipeline, lane.LanePipeline):
            pipe = pipeline
        else:
            cfg = lane.PipelineConfig.synthetic_f1tenth() if pipeline is None else pipeline
            if camera_info_topic is not None:
                cfg = _with_camera(reader, camera_info_topic, cfg, mount, grid)
            pipe = lane.LanePipeline(cfg)
        stamps: list[int] = []
        estimates: list[lane.LaneEstimate] = []
        for conn, t_ns, raw in reader.messages(connections=conns):
            if limit is not None and len(estimates) >= limit:
                break
            msg: Any = reader.deserialize(raw, conn.msgtype)
            if conn.msgtype == _COMPRESSED:
                frame = _decode_compressed(msg)
            else:
                img, order = image_to_array(msg)
                frame = to_bgr(img, order)
            i = len(estimates)
            if speeds is not None and i >= len(speeds):
                raise LanempcError(f"speed has {len(speeds)} values, the bag has more frames")
            v = speeds[i] if speeds is not None else float(speed)  # type: ignore[arg-type]
            estimates.append(pipe.process(frame, speed=v))
            st = msg.header.stamp
            stamp = int(st.sec) * 1_000_000_000 + int(st.nanosec)
            stamps.append(stamp if stamp else int(t_ns))
    return Replay(np.asarray(stamps, dtype=np.int64), estimates)


def _with_camera(
    reader: Any,
    topic: str,
    cfg: lane.PipelineConfig,
    mount: lane.CameraMount | None,
    grid: tuple[float, float, float, float, float] | None,
) -> lane.PipelineConfig:
    conns = [c for c in reader.connections if c.topic == topic and c.msgtype == _INFO]
    if not conns:
        raise LanempcError(f"no CameraInfo topic {topic!r} in the bag")
    for conn, _t, raw in reader.messages(connections=conns):
        apply_camera(cfg, camera_from_info(reader.deserialize(raw, conn.msgtype)), mount, grid)
        return cfg
    raise LanempcError(f"CameraInfo topic {topic!r} holds no message")
