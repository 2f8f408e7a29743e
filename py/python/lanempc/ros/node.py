"""The lanempc ROS 2 node (rclpy): camera frames in, ``geometry_msgs/Twist`` out.

Subscribes ``sensor_msgs/Image`` (``image_topic``), optionally
``sensor_msgs/CameraInfo`` (``camera_info_topic``: undistortion and, with
the ``camera_mount.*`` parameters (m, rad; default: the pipeline preset's
mount) and ``birds_eye_grid``, the metric bird's-eye geometry; see
:func:`lanempc.ros.core.apply_camera`)
and ``nav_msgs/Odometry`` (``odom_topic``: measured speed and yaw rate).
Each frame runs the lane pipeline and the chosen controller and publishes:

- ``cmd_topic`` (``geometry_msgs/Twist``): ``linear.x`` the speed (m/s),
  ``angular.z`` the yaw rate ``v tan(delta)/L`` (rad/s, standard) or, with
  ``steering_convention:=steering_angle``, the steering angle (rad, the
  original authors' convention);
- ``lane_path_topic`` (``nav_msgs/Path``): the detected centre line;
- ``lane_state_topic`` (``std_msgs/Float64MultiArray``): offset (m),
  heading (rad), curvature (1/m), lane width (m), confidence;
- ``predicted_path_topic`` (``nav_msgs/Path``): the MPC's predicted path;
- ``diagnostics_topic`` (``diagnostic_msgs/DiagnosticArray``): lane status,
  controller status, solve and pipeline times.

Paths are in ``frame_id`` (default ``base_link``: x forward, y left, m;
origin under the rear axle) at the frame's time stamp. Every setting is a
ROS parameter (``ros2 param list /lanempc``); changing one at run time
rebuilds the pipeline and the controller (a bad value is refused with the
reason). Start it with ``python -m lanempc.ros`` or ``lanempc-ros``
(``--ros-args -p controller:=pid -p speed:=1.0 ...``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

try:
    import rclpy
    import rclpy.executors
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue  # type: ignore[import-untyped]
    from geometry_msgs.msg import PoseStamped, Twist  # type: ignore[import-untyped]
    from nav_msgs.msg import Odometry, Path  # type: ignore[import-untyped]
    from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult  # type: ignore[import-untyped]
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile, qos_profile_sensor_data
    from sensor_msgs.msg import CameraInfo, Image  # type: ignore[import-untyped]
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension  # type: ignore[import-untyped]
except ImportError as _missing:  # pragma: no cover - depends on the install
    raise ImportError(
        "lanempc.ros.node needs ROS 2 (rclpy and the message packages): "
        "pip install 'lanempc[ros]' or source a ROS 2 installation"
    ) from _missing

from lanempc import LanempcError, lane
from lanempc.ros import core
from lanempc.ros.convert import camera_from_info, image_to_array, to_bgr

#: Topic parameters and their defaults.
TOPICS = {
    "image_topic": "image_raw",
    "camera_info_topic": "camera_info",
    "odom_topic": "odom",
    "cmd_topic": "cmd_vel",
    "lane_path_topic": "lanempc/lane",
    "lane_state_topic": "lanempc/lane_state",
    "predicted_path_topic": "lanempc/predicted_path",
    "diagnostics_topic": "/diagnostics",
}

#: Camera-mount parameters (``lanempc.lane.CameraMount`` fields: m, rad).
MOUNT_FIELDS = ("x", "y", "height", "roll", "pitch", "yaw")

_LEVEL = {"ok": DiagnosticStatus.OK, "one_side": DiagnosticStatus.WARN}


def _stamp_s(stamp: Any) -> float:
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def _ros_value(v: Any) -> Any:
    """A config value as a ROS parameter value (nested lists flattened)."""
    if isinstance(v, (list, tuple)):
        flat: list[Any] = []
        for x in v:
            flat.extend(x if isinstance(x, (list, tuple)) else [x])
        return [float(x) for x in flat] if any(isinstance(x, float) for x in flat) else flat
    if isinstance(v, np.ndarray):
        return [float(x) for x in v.ravel()]
    return v


class LaneMpcNode(Node):
    """The lanempc node (see the module docs for topics and parameters)."""

    def __init__(self, name: str = "lanempc", **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self._dyn = ParameterDescriptor(dynamic_typing=True)
        self._names: list[str] = []
        self._declare_all()
        self._camera: lane.Camera | None = None
        self._odom: tuple[float, float] | None = None
        self._frames = 0
        self.core = self._build(self._values())
        self.add_on_set_parameters_callback(self._on_set)
        p = self._value
        qos = qos_profile_sensor_data if p("image_qos") == "sensor_data" else QoSProfile(depth=10)
        self.create_subscription(Image, p("image_topic"), self._on_image, qos)
        if p("camera_info_topic"):
            self.create_subscription(CameraInfo, p("camera_info_topic"), self._on_info, qos)
        if p("odom_topic"):
            self.create_subscription(Odometry, p("odom_topic"), self._on_odom, 10)
        self.pub_cmd = self.create_publisher(Twist, p("cmd_topic"), 10)
        self.pub_lane = self.create_publisher(Path, p("lane_path_topic"), 10)
        self.pub_state = self.create_publisher(Float64MultiArray, p("lane_state_topic"), 10)
        self.pub_pred = self.create_publisher(Path, p("predicted_path_topic"), 10)
        self.pub_diag = self.create_publisher(DiagnosticArray, p("diagnostics_topic"), 10)

    # ---- parameters ---------------------------------------------------------------

    def _declare(self, name: str, value: Any, dynamic: bool = False) -> None:
        self._names.append(name)
        if dynamic or value is None or value == []:
            self.declare_parameter(name, _ros_value(value), self._dyn)
        else:
            self.declare_parameter(name, _ros_value(value))

    def _declare_all(self) -> None:
        for k, v in TOPICS.items():
            self._declare(k, v)
        self._declare("frame_id", "base_link")
        self._declare("image_qos", "sensor_data")
        for k, v in core.CoreConfig().__dict__.items():
            self._declare(k, v)
        car = self._declare_get("vehicle", "f1tenth")
        for k, x in core.vehicle_params(car).to_dict().items():
            self._declare(f"vehicle.{k}", float(x))
        pipe = self._declare_get("pipeline", "synthetic_f1tenth")
        for k, v in core.pipeline_config(pipe).to_dict().items():
            if isinstance(v, (bool, int, float, str)):
                self._declare(f"pipeline.{k}", v)
        # The camera's pose on the car: the preset's own for a metric ("mount")
        # bird's-eye view, so that a CameraInfo alone changes only intrinsics.
        preset = core.pipeline_config(pipe).birds_eye_mount
        mount = preset[1] if preset is not None else lane.CameraMount()
        for k in MOUNT_FIELDS:
            self._declare(f"camera_mount.{k}", float(getattr(mount, k)))
        self._declare("birds_eye_grid", [], dynamic=True)
        name = core.controller_name(self._value("controller"))
        cfg = self._default_controller_config(name)
        for k, v in core.config_fields(cfg).items():
            self._declare(f"{self._prefix(name)}.{k}", v, dynamic=v is None or isinstance(v, list))

    def _declare_get(self, name: str, default: Any) -> Any:
        self._declare(name, default)
        return self._value(name)

    def _value(self, name: str) -> Any:
        return self.get_parameter(name).value

    def _values(self) -> dict[str, Any]:
        return {p.name: p.value for p in self.get_parameters(self._names)}

    @staticmethod
    def _prefix(controller: str) -> str:
        return controller.replace("-", "_")

    def _default_controller_config(self, name: str) -> object:
        cfg_cls = core.CONTROLLERS[name][1]
        return cfg_cls(v_ref=float(self._value("speed"))) if name == "mpc" else cfg_cls()

    def _build(self, values: dict[str, Any]) -> core.LaneMpcCore:
        """A new core from parameter values (``LanempcError`` for a bad one)."""

        def group(prefix: str) -> dict[str, Any]:
            n = len(prefix) + 1
            return {k[n:]: v for k, v in values.items() if k.startswith(prefix + ".")}

        fields = core.CoreConfig().__dict__
        cfg = core.CoreConfig(**{k: type(d)(values[k]) for k, d in fields.items()})
        params = core.vehicle_params(values["vehicle"], **group("vehicle"))
        pipe = core.pipeline_config(values["pipeline"], **group("pipeline"))
        self._apply_geometry(pipe, lane.CameraMount(**group("camera_mount")), values["birds_eye_grid"])
        name = core.controller_name(cfg.controller)
        default = core.config_fields(self._default_controller_config(name))
        ctrl: dict[str, Any] = {}
        for k, v in group(self._prefix(name)).items():
            if v is None:
                continue
            shape = np.shape(default[k]) if k in default else ()
            # Matrices travel flattened (ROS parameters are at most 1-D).
            ctrl[k] = np.reshape(v, shape).tolist() if len(shape) > 1 else v
        ctrl_cfg = core.CONTROLLERS[name][1](**ctrl)
        return core.LaneMpcCore(cfg, params, pipe, ctrl_cfg)

    def _apply_geometry(self, pipe: lane.PipelineConfig, mount: lane.CameraMount, grid: Any) -> None:
        """The bird's-eye geometry from the CameraInfo camera (or the preset's),
        the ``camera_mount.*`` parameters and ``birds_eye_grid`` (empty: the
        preset's grid); a homography preset keeps its homography unless
        ``birds_eye_grid`` is set."""
        if grid is not None and len(grid) not in (0, 5):
            raise LanempcError(
                "birds_eye_grid must be empty or [x_near, x_far, y_left, y_right, px_per_m] "
                f"(m, m, m, m, px/m), got {len(grid)} values"
            )
        g = tuple(float(x) for x in grid) if grid else None
        current = pipe.birds_eye_mount
        use_mount = current is not None or g is not None
        if self._camera is not None:
            core.apply_camera(pipe, self._camera, mount if use_mount else None, g)  # type: ignore[arg-type]
        elif current is not None and (mount != current[1] or g is not None):
            pipe.set_birds_eye_mount(current[0], mount, g)  # type: ignore[arg-type]
        elif g is not None:
            raise LanempcError(
                "birds_eye_grid on a homography pipeline needs the camera: publish camera_info"
            )

    def _on_set(self, params: Sequence[Parameter]) -> SetParametersResult:
        values = self._values()
        for prm in params:
            values[prm.name] = prm.value
        fixed = set(TOPICS) | {"image_qos"}
        if any(prm.name in fixed for prm in params):
            return SetParametersResult(successful=False, reason="topics are fixed at start-up")
        if values["controller"] != self._value("controller") or values["vehicle"] != self._value(
            "vehicle"
        ) or values["pipeline"] != self._value("pipeline"):
            return SetParametersResult(
                successful=False,
                reason="controller, vehicle and pipeline presets are chosen at start-up "
                "(their fields can be changed)",
            )
        try:
            self.core = self._build(values)
        except Exception as e:  # noqa: BLE001 - any refusal goes back to the caller
            names = ", ".join(prm.name for prm in params)
            return SetParametersResult(
                successful=False, reason=f"{names}: {type(e).__name__}: {e}"
            )
        return SetParametersResult(successful=True)

    # ---- camera geometry ----------------------------------------------------------

    def _on_info(self, msg: CameraInfo) -> None:
        try:
            cam = camera_from_info(msg)
        except LanempcError as e:
            self.get_logger().error(f"camera_info refused: {e}", throttle_duration_sec=5.0)
            return
        if self._camera is not None and np.array_equal(cam.K, self._camera.K) and np.array_equal(
            cam.dist, self._camera.dist
        ):
            return
        old = self._camera
        self._camera = cam
        try:
            self.core = self._build(self._values())
        except LanempcError as e:
            self._camera = old
            self.get_logger().error(f"camera_info refused: {e}", throttle_duration_sec=5.0)
            return
        self.get_logger().info(f"camera geometry from camera_info: fx={cam.fx:.1f} px")

    # ---- frames -------------------------------------------------------------------

    def _on_odom(self, msg: Odometry) -> None:
        tw = msg.twist.twist
        self._odom = (float(tw.linear.x), float(tw.angular.z))

    def _on_image(self, msg: Image) -> None:
        try:
            img, order = image_to_array(msg)
        except LanempcError as e:
            self.get_logger().error(f"image refused: {e}", throttle_duration_sec=5.0)
            return
        t = _stamp_s(msg.header.stamp)
        if t == 0.0:
            t = time.monotonic()
        v, wz = self._odom if self._odom is not None else (None, None)
        try:
            step = self.core.step(to_bgr(img, order), t, v, wz)
        except LanempcError as e:
            self.get_logger().error(f"frame failed: {e}", throttle_duration_sec=5.0)
            step = None
        self._frames += 1
        cmd = Twist()
        if step is not None:
            cmd.linear.x = float(step.speed)
            cmd.angular.z = float(step.angular_z)
        self.pub_cmd.publish(cmd)
        if step is not None:
            self._publish_outputs(msg, step)

    def _path(self, header: Any, pts: np.ndarray) -> Path:
        path = Path()
        path.header.stamp = header.stamp
        path.header.frame_id = self._value("frame_id")
        for row in pts:
            ps = PoseStamped()
            ps.header = path.header
            ps.pose.position.x, ps.pose.position.y = float(row[0]), float(row[1])
            yaw = float(row[2]) if len(row) > 2 else 0.0
            ps.pose.orientation.z, ps.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
            path.poses.append(ps)
        return path

    def _publish_outputs(self, msg: Image, step: core.Step) -> None:
        est = step.estimate
        self.pub_lane.publish(self._path(msg.header, step.center))
        state = Float64MultiArray()
        labels = "offset_m,heading_rad,curvature_1pm,lane_width_m,confidence"
        state.layout.dim = [MultiArrayDimension(label=labels, size=5, stride=5)]
        state.data = [float(x) for x in (est.offset, est.heading, est.curvature, est.lane_width, est.confidence)]
        self.pub_state.publish(state)
        if step.predicted.shape[0]:
            self.pub_pred.publish(self._path(msg.header, step.predicted))
        self.pub_diag.publish(self._diagnostics(msg, step))

    def _diagnostics(self, msg: Image, step: core.Step) -> DiagnosticArray:
        est, d = step.estimate, step.diagnostics
        arr = DiagnosticArray()
        arr.header.stamp = msg.header.stamp
        kv = lambda k, v: KeyValue(key=k, value=str(v))  # noqa: E731
        lane_st = DiagnosticStatus(
            level=_LEVEL.get(est.status, DiagnosticStatus.ERROR),
            name="lanempc: lane",
            message=est.status,
            hardware_id=self._value("image_topic"),
        )
        lane_st.values = [
            kv("offset_m", est.offset),
            kv("heading_rad", est.heading),
            kv("curvature_1pm", est.curvature),
            kv("lane_width_m", est.lane_width),
            kv("confidence", est.confidence),
            kv("pipeline_time_s", step.lane_time_s),
            kv("frames", self._frames),
        ]
        ok = d is not None and d.ok
        ctl = DiagnosticStatus(
            level=DiagnosticStatus.OK if ok else DiagnosticStatus.WARN,
            name=f"lanempc: {self.core.controller_name}",
            message=d.status if d is not None else ("stopped" if step.speed == 0 else "holding"),
            hardware_id=self._value("cmd_topic"),
        )
        ctl.values = [
            kv("steer_rad", step.steer),
            kv("speed_mps", step.speed),
            kv("angular_z", step.angular_z),
            kv("step_time_s", step.step_time_s),
        ]
        if d is not None:
            ctl.values += [kv("solve_time_s", d.solve_time_s), kv("iterations", d.iterations)]
        arr.status = [lane_st, ctl]
        return arr


def main(args: list[str] | None = None) -> None:
    """Runs the node until Ctrl-C (``python -m lanempc.ros [--ros-args ...]``)."""
    rclpy.init(args=args)
    node = LaneMpcNode()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
