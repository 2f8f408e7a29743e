"""lanempc.ros: the ROS 2 node in a closed loop over real ROS topics, the
Twist conventions, and bag replay (rosbags).

The closed loop is an in-process ROS 2 graph (one rclpy context, its own
domain id, automatic discovery off so nothing leaves the process): a camera
node renders ``lane.SynthCamera`` frames at the simulated car's pose, the
lanempc node steers, a plant node integrates ``vehicle.SingleTrack``
(CommonRoad ST) behind a steering servo. The truth the car is held to is
the analytic circle of the road, not anything the pipeline computes.
"""

from __future__ import annotations

import math
import os
import time

# Before rclpy loads its middleware: no discovery beyond this process.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "OFF"
os.environ.pop("ROS_LOCALHOST_ONLY", None)

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import Twist
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry, Path
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import Float64MultiArray

from lanempc import lane, vehicle
from lanempc.ros import angular_z, replay, steer_from_twist
from lanempc.ros.convert import image_to_array
from lanempc.ros.node import LaneMpcNode

RATE_HZ = 30.0
RADIUS = 5.0  # m, left-hand bend (the 1:10 `curve`)
SPEED = 1.5  # m/s


@pytest.fixture
def ctx():
    c = rclpy.Context()
    rclpy.init(context=c, domain_id=1 + os.getpid() % 100)
    yield c
    rclpy.shutdown(context=c)


def bend_camera() -> lane.SynthCamera:
    """A left bend of radius RADIUS through the origin, heading +x (centre (0, R))."""
    cfg = lane.SynthConfig.f1tenth_default()
    cfg.road, cfg.radius = "curve", RADIUS
    cfg.road_start, cfg.road_end = -2.0, 2 * math.pi * RADIUS - 2.5
    return lane.SynthCamera(cfg)


def image_msg(frame: np.ndarray, t: float, encoding: str = "bgr8") -> Image:
    msg = Image()
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(t), int(round((t % 1) * 1e9))
    msg.header.frame_id = "camera"
    msg.height, msg.width = frame.shape[:2]
    msg.encoding, msg.step = encoding, frame.shape[1] * 3
    msg.data = frame.tobytes()
    return msg


def info_msg(cam: lane.Camera) -> CameraInfo:
    msg = CameraInfo()
    msg.width, msg.height = cam.width, cam.height
    msg.distortion_model = "plumb_bob"
    msg.d = [float(v) for v in cam.dist]
    msg.k = [float(v) for v in np.asarray(cam.K).ravel()]
    return msg


class Plant(Node):
    """CommonRoad ST car behind a steering servo (lag, rate and angle limits);
    one control period per Twist; publishes odometry (rear-axle pose)."""

    def __init__(self, context: rclpy.Context) -> None:
        super().__init__("plant", context=context)
        self.params = vehicle.VehicleParams.f1tenth()
        self.model = vehicle.SingleTrack(self.params)
        self.servo = vehicle.SteeringActuator(
            vehicle.SteeringConfig(
                min=-self.params.steer_max,
                max=self.params.steer_max,
                rate_max=self.params.steer_rate_max,
                time_constant=0.05,
            )
        )
        # CoG state; the rear axle starts at the origin heading +x.
        self.x = np.array([self.params.l_r, 0.0, 0.0, SPEED, 0.0, 0.0, 0.0])
        self.t = 0.0
        self.cog = [self.x[:2].copy()]
        self.commands: list[tuple[float, float]] = []
        self.pub = self.create_publisher(Odometry, "odom", 10)
        self.create_subscription(Twist, "cmd_vel", self.on_cmd, 10)

    def publish(self) -> None:
        sx, sy, _d, v, yaw, yaw_rate, _b = self.x
        msg = Odometry()
        msg.header.stamp.sec = int(self.t)
        msg.header.stamp.nanosec = int(round((self.t % 1) * 1e9))
        msg.pose.pose.position.x = sx - self.params.l_r * math.cos(yaw)
        msg.pose.pose.position.y = sy - self.params.l_r * math.sin(yaw)
        msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = v, yaw_rate
        self.pub.publish(msg)

    def on_cmd(self, msg: Twist) -> None:
        steer_cmd = steer_from_twist(msg.angular.z, msg.linear.x, self.params.wheelbase)
        self.commands.append((msg.linear.x, msg.angular.z))
        n = 6
        h = 1.0 / RATE_HZ / n
        for _ in range(n):
            rate = self.servo.rate_for_st(self.x[2], steer_cmd, h)
            accel = 2.0 * (msg.linear.x - self.x[3])
            self.x = self.model.step(self.x, [rate, accel], h)
        self.t += 1.0 / RATE_HZ
        self.cog.append(self.x[:2].copy())
        self.publish()


class CameraNode(Node):
    """Renders a frame at every odometry pose; sends CameraInfo with it."""

    def __init__(self, context: rclpy.Context, camera: lane.SynthCamera) -> None:
        super().__init__("synth_camera", context=context)
        self.camera = camera
        self.info = info_msg(camera.config.camera)
        self.pub = self.create_publisher(Image, "image_raw", 10)
        self.pub_info = self.create_publisher(CameraInfo, "camera_info", 10)
        self.create_subscription(Odometry, "odom", self.on_odom, 10)

    def on_odom(self, msg: Odometry) -> None:
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        yaw = 2 * math.atan2(q.z, q.w)
        frame = np.asarray(self.camera.render(p.x, p.y, yaw))
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        self.info.header.stamp = msg.header.stamp
        self.pub_info.publish(self.info)
        self.pub.publish(image_msg(frame, t))


class Recorder(Node):
    def __init__(self, context: rclpy.Context, topics: dict[str, type]) -> None:
        super().__init__("recorder", context=context)
        self.got: dict[str, list] = {t: [] for t in topics}
        for t, cls in topics.items():
            self.create_subscription(cls, t, lambda m, t=t: self.got[t].append(m), 50)


def wait_matched(ex: SingleThreadedExecutor, pubs: list, timeout: float = 10.0) -> None:
    end = time.monotonic() + timeout
    while any(p.get_subscription_count() == 0 for p in pubs):
        assert time.monotonic() < end, "ROS endpoints did not match"
        ex.spin_once(timeout_sec=0.01)


def lanempc_node(ctx, name: str = "lanempc", **params) -> LaneMpcNode:
    overrides = [Parameter(k, value=v) for k, v in {"image_qos": "reliable", **params}.items()]
    return LaneMpcNode(name, context=ctx, parameter_overrides=overrides)


def test_closed_loop_stays_in_lane_on_a_bend(ctx) -> None:
    camera = bend_camera()
    plant = Plant(ctx)
    cam_node = CameraNode(ctx, camera)
    node = lanempc_node(ctx, controller="mpc", speed=SPEED)
    rec = Recorder(
        ctx,
        {
            "lanempc/lane": Path,
            "lanempc/predicted_path": Path,
            "lanempc/lane_state": Float64MultiArray,
            "/diagnostics": DiagnosticArray,
        },
    )
    ex = SingleThreadedExecutor(context=ctx)
    for n in (plant, cam_node, node, rec):
        ex.add_node(n)
    wait_matched(ex, [plant.pub, cam_node.pub, cam_node.pub_info, node.pub_cmd, node.pub_diag])
    steps = int(4.0 * RATE_HZ)  # 6 m of the bend, 69 degrees
    plant.publish()
    end = time.monotonic() + 120.0
    while len(plant.commands) < steps:
        assert time.monotonic() < end, f"the loop stalled after {len(plant.commands)} periods"
        ex.spin_once(timeout_sec=0.5)
    for _ in range(20):
        ex.spin_once(timeout_sec=0.01)

    # Truth: the CoG's distance from the bend's centre (0, R).
    cog = np.array(plant.cog[: steps + 1])
    e_y = RADIUS - np.hypot(cog[:, 0], cog[:, 1] - RADIUS)
    arc = RADIUS * math.atan2(cog[-1, 0], RADIUS - cog[-1, 1])
    p = plant.params
    assert arc > 5.5, f"only {arc:.2f} m of the bend driven"
    margin = (0.8 - p.width) / 2  # body inside the 0.8 m lane
    assert np.max(np.abs(e_y)) < margin, np.max(np.abs(e_y))
    assert np.max(np.abs(e_y[steps // 2 :])) < 0.05, np.max(np.abs(e_y[steps // 2 :]))

    # Standard Twist: angular.z = v tan(steer) / L, v = linear.x.
    v, wz = np.array(plant.commands).T
    assert np.allclose(v, SPEED)
    assert np.mean(wz[steps // 2 :]) == pytest.approx(SPEED / RADIUS, rel=0.15)
    diag = rec.got["/diagnostics"][-1].status
    keys = {s.name: {kv.key: kv.value for kv in s.values} for s in diag}
    ctl = keys["lanempc: mpc"]
    assert float(ctl["angular_z"]) == pytest.approx(
        angular_z(float(ctl["steer_rad"]), float(ctl["speed_mps"]), p.wheelbase)
    )
    assert float(ctl["solve_time_s"]) >= 0
    assert diag[0].message in ("ok", "one_side")
    # Lane estimate and predicted path: in base_link, ahead of the car, bending left.
    lane_path = rec.got["lanempc/lane"][-1]
    pred = rec.got["lanempc/predicted_path"][-1]
    assert lane_path.header.frame_id == pred.header.frame_id == "base_link"
    xs = [ps.pose.position.x for ps in pred.poses]
    assert len(xs) == node.core.controller.config.horizon and np.all(np.diff(xs) > 0)
    assert pred.poses[-1].pose.position.y > 0
    state = rec.got["lanempc/lane_state"][-1]
    assert state.data[2] == pytest.approx(1 / RADIUS, rel=0.25)
    for n in (plant, cam_node, node, rec):
        n.destroy_node()
    ex.shutdown()


def test_twist_conventions_carry_the_same_steering(ctx) -> None:
    """One frame to two nodes: the standard one's yaw rate and the authors'
    steering angle are the same steering command."""
    std = lanempc_node(ctx, "std", controller="stanley", speed=1.2)
    authors = lanempc_node(
        ctx, "authors", controller="stanley", speed=1.2, steering_convention="steering_angle",
        cmd_topic="cmd_angle",
    )
    src = Node("src", context=ctx)
    pub = src.create_publisher(Image, "image_raw", 10)
    rec = Recorder(ctx, {"cmd_vel": Twist, "cmd_angle": Twist})
    ex = SingleThreadedExecutor(context=ctx)
    for n in (std, authors, src, rec):
        ex.add_node(n)
    wait_matched(ex, [pub, std.pub_cmd, authors.pub_cmd])
    frame = np.asarray(bend_camera().render(0.0, 0.1, 0.05))
    pub.publish(image_msg(frame, 1.0))
    end = time.monotonic() + 30
    while not (rec.got["cmd_vel"] and rec.got["cmd_angle"]):
        assert time.monotonic() < end
        ex.spin_once(timeout_sec=0.1)
    a, b = rec.got["cmd_vel"][0], rec.got["cmd_angle"][0]
    L = vehicle.VehicleParams.f1tenth().wheelbase
    assert a.linear.x == b.linear.x == pytest.approx(1.2)
    assert abs(b.angular.z) > 0.01  # a real steering command, not a zero
    assert math.atan(L * a.angular.z / a.linear.x) == pytest.approx(b.angular.z, abs=1e-12)
    for n in (std, authors, src, rec):
        n.destroy_node()
    ex.shutdown()


def test_bad_parameter_is_refused_with_reason(ctx) -> None:
    node = lanempc_node(ctx, controller="mpc")
    r = node.set_parameters([Parameter("mpc.horizon", value=-3)])[0]
    assert not r.successful and "horizon" in r.reason
    assert node.core.controller.config.horizon == 20
    r = node.set_parameters([Parameter("mpc.horizon", value=12)])[0]
    assert r.successful and node.core.controller.config.horizon == 12
    with pytest.raises(Exception, match="unknown controller"):
        lanempc_node(ctx, "bad", controller="no-such")
    node.destroy_node()
    # Every controller builds from its parameters, and its fields are live.
    for name, field, value in [
        ("pid", "pid.kp", 0.5),
        ("stanley", "stanley.k", 1.0),
        ("pure_pursuit", "pure_pursuit.lookahead_min", 0.4),
        ("lqr", "lqr.r", 2.0),
    ]:
        n = lanempc_node(ctx, f"n_{name}", controller=name)
        assert n.set_parameters([Parameter(field, value=value)])[0].successful
        assert getattr(n.core.controller.config, field.split(".")[1]) == value
        n.destroy_node()


def test_conversions() -> None:
    for conv in ("yaw_rate", "steering_angle"):
        for d in (-0.3, 0.0, 0.2):
            wz = angular_z(d, 1.5, 0.33, conv)
            assert steer_from_twist(wz, 1.5, 0.33, conv) == pytest.approx(d, abs=1e-12)
    assert angular_z(0.2, 2.0, 0.5) == pytest.approx(2.0 * math.tan(0.2) / 0.5)
    frame = np.arange(4 * 5 * 3, dtype=np.uint8).reshape(4, 5, 3)
    padded = np.zeros((4, 16), dtype=np.uint8)
    padded[:, :15] = frame[:, :, ::-1].reshape(4, 15)
    msg = image_msg(frame, 0.0, "rgb8")
    msg.step, msg.data = 16, padded.tobytes()
    img, order = image_to_array(msg)
    assert order == "rgb" and np.array_equal(img[:, :, ::-1], frame)


def write_bag(path, frames: list[np.ndarray], cam: lane.Camera) -> None:
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_KILTED)
    Img, Hdr, Time = ts.types["sensor_msgs/msg/Image"], ts.types["std_msgs/msg/Header"], ts.types[
        "builtin_interfaces/msg/Time"
    ]
    Info, Roi = ts.types["sensor_msgs/msg/CameraInfo"], ts.types["sensor_msgs/msg/RegionOfInterest"]
    with Writer(path, version=9) as w:
        c_img = w.add_connection("/camera/image_raw", Img.__msgtype__, typestore=ts)
        c_rgb = w.add_connection("/camera/image_rgb", Img.__msgtype__, typestore=ts)
        c_info = w.add_connection("/camera/camera_info", Info.__msgtype__, typestore=ts)
        for i, f in enumerate(frames):
            t_ns = 1_000_000_000 + i * 33_333_333
            hdr = Hdr(stamp=Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9), frame_id="camera")
            for conn, data, enc in ((c_img, f, "bgr8"), (c_rgb, f[:, :, ::-1], "rgb8")):
                m = Img(header=hdr, height=f.shape[0], width=f.shape[1], encoding=enc,
                        is_bigendian=0, step=f.shape[1] * 3,
                        data=np.ascontiguousarray(data).reshape(-1))
                w.write(conn, t_ns, ts.serialize_cdr(m, Img.__msgtype__))
            if i == 0:
                info = Info(
                    header=hdr, height=cam.height, width=cam.width, distortion_model="plumb_bob",
                    d=np.zeros(5), k=np.asarray(cam.K, dtype=np.float64).ravel(), r=np.eye(3).ravel(),
                    p=np.zeros(12), binning_x=0, binning_y=0,
                    roi=Roi(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False),
                )
                w.write(c_info, t_ns, ts.serialize_cdr(info, Info.__msgtype__))


def test_bag_replay_matches_truth_and_direct_pipeline(tmp_path) -> None:
    cfg = lane.SynthConfig.f1tenth_default()
    cfg.road, cfg.road_start, cfg.road_end = "straight", -5.0, 100.0
    cam = lane.SynthCamera(cfg)
    # The car drives 1.5 m/s along a straight lane, 0.1 m right of its centre
    # line and 0.04 rad to the left of it (it drifts 2 mm left per frame).
    poses = [(0.05 * i, -0.1 + 0.05 * i * math.tan(0.04), 0.04) for i in range(16)]
    frames = [np.asarray(cam.render(*p)) for p in poses]
    truth = [cam.lane_truth(*p) for p in poses]
    bag = tmp_path / "synth_bag"
    write_bag(bag, frames, cfg.camera)

    r = replay(bag, "/camera/image_raw", speed=1.5, camera_info_topic="/camera/camera_info")
    assert len(r) == len(frames)
    assert np.array_equal(r.stamps_ns, 1_000_000_000 + np.arange(16) * 33_333_333)
    assert r.status == ["ok"] * 16
    # Truth: the renderer's own geometry of the road at each pose.
    off_true = np.array([t["lateral_offset"] for t in truth])
    head_true = np.array([t["heading_error"] for t in truth])
    assert np.max(np.abs(r.offset - off_true)) < 0.013 * 0.8
    assert np.max(np.abs(r.heading - head_true)) < math.radians(0.6)

    # Same frames straight into a fresh pipeline: identical estimates (the
    # bag path loses nothing), and the rgb8 copy of the topic reads the same.
    pipe = lane.LanePipeline(lane.PipelineConfig.synthetic_f1tenth())
    direct = [pipe.process(f, speed=1.5) for f in frames]
    assert [e.to_dict() for e in r.estimates] == [e.to_dict() for e in direct]
    rgb = replay(bag, "/camera/image_rgb", speed=1.5, limit=5)
    assert [e.to_dict() for e in rgb.estimates] == [e.to_dict() for e in direct[:5]]

    with pytest.raises(Exception, match="no topic"):
        replay(bag, "/nope")
    with pytest.raises(Exception, match="not images"):
        replay(bag, "/camera/camera_info")


def other_camera() -> tuple[lane.Camera, lane.CameraMount, lane.SynthCamera]:
    """A camera and mount the 1:10 preset does not know (wider lens, lower,
    steeper), and a straight road rendered through them."""
    cam = lane.Camera.pinhole(640, 480, 300.0, 305.0, 330.0, 250.0)
    mount = lane.CameraMount(x=0.15, y=0.02, height=0.20, pitch=math.radians(27.0))
    cfg = lane.SynthConfig.f1tenth_default()
    cfg.road, cfg.road_start, cfg.road_end = "straight", -5.0, 100.0
    cfg.camera, cfg.mount = cam, mount
    return cam, mount, lane.SynthCamera(cfg)


def test_camera_info_and_mount_parameters_set_the_geometry(ctx) -> None:
    """A camera the preset does not know: its CameraInfo plus the
    ``camera_mount.*`` parameters give estimates that match the renderer's
    truth; the preset's own mount is the default."""
    cam_true, mount, synth = other_camera()
    pose = (1.0, 0.08, -0.05)
    frame = np.asarray(synth.render(*pose))
    truth = synth.lane_truth(*pose)

    plain = lanempc_node(ctx, "plain")
    preset_mount = lane.PipelineConfig.synthetic_f1tenth().birds_eye_mount[1]
    assert plain.get_parameter("camera_mount.pitch").value == pytest.approx(preset_mount.pitch)
    node = lanempc_node(
        ctx, "mounted", **{f"camera_mount.{k}": float(getattr(mount, k)) for k in
                           ("x", "y", "height", "roll", "pitch", "yaw")}
    )
    node._on_info(info_msg(cam_true))
    plain._on_info(info_msg(cam_true))
    est = node.core.step(frame, 1.0, 1.5, 0.0).estimate
    assert est.status == "ok"
    assert est.offset == pytest.approx(truth["lateral_offset"], abs=0.012)
    assert est.heading == pytest.approx(truth["heading_error"], abs=math.radians(0.8))
    assert est.lane_width == pytest.approx(0.8, abs=0.03)
    # The intrinsics alone (preset mount) are not enough for this camera.
    wrong = plain.core.step(frame, 1.0, 1.5, 0.0).estimate
    assert wrong.status != "ok" or abs(wrong.lane_width - 0.8) > 0.05
    # A malformed grid is refused with its reason, and the node keeps running.
    r = node.set_parameters([Parameter("birds_eye_grid", value=[0.3, 2.3, 0.6])])[0]
    assert not r.successful and "birds_eye_grid" in r.reason
    r = node.set_parameters([Parameter("birds_eye_grid", value=[0.4, 2.4, 0.6, -0.6, 100.0])])[0]
    assert r.successful
    assert node.core.step(frame, 1.1, 1.5, 0.0).estimate.status in ("ok", "predicted")
    for n in (plain, node):
        n.destroy_node()


def test_bag_replay_with_another_camera_and_its_mount(tmp_path) -> None:
    cam_true, mount, synth = other_camera()
    poses = [(0.05 * i, 0.06, -0.02) for i in range(6)]
    write_bag(tmp_path / "bag", [np.asarray(synth.render(*p)) for p in poses], cam_true)
    r = replay(tmp_path / "bag", "/camera/image_raw", speed=1.5,
               camera_info_topic="/camera/camera_info", mount=mount)
    truth = np.array([synth.lane_truth(*p)["lateral_offset"] for p in poses])
    assert r.status == ["ok"] * 6
    assert np.max(np.abs(r.offset - truth)) < 0.012
    # The bag's CameraInfo without the mount: the preset's mount, not this camera's.
    wrong = replay(tmp_path / "bag", "/camera/image_raw", speed=1.5,
                   camera_info_topic="/camera/camera_info")
    ok = [i for i, s in enumerate(wrong.status) if s == "ok"]
    assert len(ok) < 6 or np.max(np.abs(wrong.offset - truth)) > 0.02
