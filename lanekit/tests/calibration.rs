//! Intrinsic and extrinsic calibration against synthetic boards projected with
//! a known camera by `CameraModel::project`, and against OpenCV's
//! `calibrateCamera` on the Udacity photos (fixture written by
//! `scripts/fixtures/opencv_calibration.py`).
#![allow(clippy::unwrap_used)]

use lanekit::calib::extrinsics::{ground_homography_from_board, mount_from_ground_board};
use lanekit::calib::intrinsics::{
    board_points, calibrate, CalibrationConfig, CalibrationFlags, ViewPose,
};
use lanekit::camera::{CameraIntrinsics, CameraModel, Distortion};
use lanekit::geometry::CameraMount;
use lanekit::LaneError;

/// xorshift64* with Box–Muller, deterministic.
struct Rng(u64);
impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.uniform()
    }
    fn gauss(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }
}

fn true_camera() -> CameraModel {
    CameraModel::new(
        CameraIntrinsics {
            fx: 1150.0,
            fy: 1145.0,
            cx: 665.0,
            cy: 388.0,
            skew: 0.0,
            width: 1280,
            height: 720,
        },
        Distortion {
            k1: -0.24,
            k2: -0.05,
            p1: -0.0007,
            p2: 0.0001,
            k3: 0.02,
        },
    )
    .unwrap()
}

const PATTERN: (usize, usize) = (9, 6);
const SQUARE: f64 = 0.025;

/// Random board poses (tilts up to ±35°, 0.25–0.45 m away) whose corners all
/// project inside the image; pixels from `CameraModel::project` plus noise.
fn synth_views(
    cam: &CameraModel,
    n: usize,
    noise: f64,
    tilt: f64,
    seed: u64,
) -> (Vec<Vec<[f64; 2]>>, Vec<ViewPose>) {
    let obj = board_points(PATTERN, SQUARE);
    let mut rng = Rng(seed);
    let mut views = Vec::new();
    let mut poses = Vec::new();
    let (bw, bh) = (8.0 * SQUARE, 5.0 * SQUARE);
    while views.len() < n {
        let ax = rng.range(-tilt, tilt).to_radians();
        let ay = rng.range(-tilt, tilt).to_radians();
        let az = rng.range(-20.0, 20.0).to_radians();
        let rot = nalgebra::Rotation3::from_euler_angles(ax, ay, az);
        let z = rng.range(0.25, 0.45);
        let centre = nalgebra::Vector3::new(rng.range(-0.08, 0.08), rng.range(-0.05, 0.05), z);
        let t = centre - rot * nalgebra::Vector3::new(bw / 2.0, bh / 2.0, 0.0);
        let w = rot.scaled_axis();
        let pose = ViewPose {
            rotation: [w.x, w.y, w.z],
            translation: [t.x, t.y, t.z],
        };
        let px: Option<Vec<[f64; 2]>> = obj
            .iter()
            .map(|p| cam.project(pose.transform(*p)))
            .collect();
        let Some(px) = px else { continue };
        if px
            .iter()
            .any(|q| q[0] < 10.0 || q[1] < 10.0 || q[0] > 1270.0 || q[1] > 710.0)
        {
            continue;
        }
        views.push(
            px.iter()
                .map(|q| [q[0] + noise * rng.gauss(), q[1] + noise * rng.gauss()])
                .collect(),
        );
        poses.push(pose);
    }
    (views, poses)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn recovers_known_camera_without_noise() {
    let cam = true_camera();
    let (views, poses) = synth_views(&cam, 12, 0.0, 35.0, 7);
    let cal = calibrate(
        &views,
        &board_points(PATTERN, SQUARE),
        (1280, 720),
        &CalibrationConfig::default(),
    )
    .unwrap();
    let (k, t) = (cal.camera.intrinsics, cam.intrinsics);
    eprintln!(
        "noise-free: {:?} {:?} rms {} it {}",
        k, cal.camera.distortion, cal.rms_px, cal.iterations
    );
    assert!(cal.converged);
    assert!(cal.rejected.is_empty());
    for (a, b) in [(k.fx, t.fx), (k.fy, t.fy), (k.cx, t.cx), (k.cy, t.cy)] {
        assert!(rel(a, b) < 1e-6, "{a} vs {b}");
    }
    let (d, dt) = (cal.camera.distortion.to_array(), cam.distortion.to_array());
    for i in 0..5 {
        assert!(
            (d[i] - dt[i]).abs() < 1e-4,
            "dist {i}: {} vs {}",
            d[i],
            dt[i]
        );
    }
    assert!(cal.rms_px < 1e-5, "rms {}", cal.rms_px);
    // Poses recovered too.
    for (p, q) in cal.poses.iter().zip(&poses) {
        let p = p.unwrap();
        for i in 0..3 {
            assert!((p.translation[i] - q.translation[i]).abs() < 1e-6);
            assert!((p.rotation[i] - q.rotation[i]).abs() < 1e-6);
        }
    }
    // The ROS camera_info round-trips the result.
    let info = cal.camera_info("synthetic");
    let back = lanekit::camera::CameraInfo::from_yaml(&info.to_yaml()).unwrap();
    assert!(rel(back.camera.intrinsics.fx, k.fx) < 1e-9);
}

#[test]
fn recovers_known_camera_with_noise() {
    let cam = true_camera();
    let noise = 0.1;
    let (views, _) = synth_views(&cam, 15, noise, 35.0, 11);
    let cal = calibrate(
        &views,
        &board_points(PATTERN, SQUARE),
        (1280, 720),
        &CalibrationConfig::default(),
    )
    .unwrap();
    let (k, t) = (cal.camera.intrinsics, cam.intrinsics);
    eprintln!(
        "noisy: fx {} fy {} cx {} cy {} rms {} views {:?}",
        k.fx, k.fy, k.cx, k.cy, cal.rms_px, cal.view_rms_px
    );
    assert!(cal.converged);
    assert!(cal.rejected.is_empty());
    for (a, b) in [(k.fx, t.fx), (k.fy, t.fy), (k.cx, t.cx), (k.cy, t.cy)] {
        assert!(rel(a, b) < 0.005, "{a} vs {b}");
    }
    // RMS ≈ noise·√((2N − p)/2N) per coordinate pair: close to 0.1·√2 px... the
    // RMS here is over points (both coordinates), so ≈ noise·√2.
    let expect = noise * 2f64.sqrt();
    assert!(
        (cal.rms_px - expect).abs() < 0.15 * expect,
        "rms {} vs {expect}",
        cal.rms_px
    );
}

#[test]
fn flags_hold_terms_at_zero() {
    let cam = true_camera();
    let (views, _) = synth_views(&cam, 12, 0.05, 35.0, 3);
    let cfg = CalibrationConfig {
        flags: CalibrationFlags {
            fix_k3: true,
            fix_tangential: true,
            fix_aspect: false,
        },
        ..CalibrationConfig::default()
    };
    let cal = calibrate(&views, &board_points(PATTERN, SQUARE), (1280, 720), &cfg).unwrap();
    let d = cal.camera.distortion;
    assert_eq!(d.k3, 0.0);
    assert_eq!(d.p1, 0.0);
    assert_eq!(d.p2, 0.0);
    assert!(d.k1 < -0.1, "k1 {}", d.k1);
    // Without the terms the fit is worse than with them, but still close.
    assert!(rel(cal.camera.intrinsics.fx, 1150.0) < 0.02);
}

#[test]
fn fixed_aspect_gives_square_pixels() {
    // A camera with square pixels: fix_aspect must hold fy = fx and find it.
    let mut cam = true_camera();
    cam.intrinsics.fy = cam.intrinsics.fx;
    let (views, _) = synth_views(&cam, 12, 0.0, 35.0, 8);
    let cfg = CalibrationConfig {
        flags: CalibrationFlags {
            fix_aspect: true,
            ..CalibrationFlags::default()
        },
        ..CalibrationConfig::default()
    };
    let cal = calibrate(&views, &board_points(PATTERN, SQUARE), (1280, 720), &cfg).unwrap();
    let k = cal.camera.intrinsics;
    assert_eq!(k.fx, k.fy);
    assert!(rel(k.fx, 1150.0) < 1e-6, "{k:?}");
    assert!(cal.rms_px < 1e-5);
    // On the true camera (fy ≠ fx) it cannot fit exactly: the constraint is real.
    let (views, _) = synth_views(&true_camera(), 12, 0.0, 35.0, 8);
    let cal = calibrate(&views, &board_points(PATTERN, SQUARE), (1280, 720), &cfg).unwrap();
    assert_eq!(cal.camera.intrinsics.fx, cal.camera.intrinsics.fy);
    assert!(cal.rms_px > 0.05, "rms {}", cal.rms_px);
}

#[test]
fn shuffled_view_is_rejected() {
    let cam = true_camera();
    let (mut views, _) = synth_views(&cam, 12, 0.1, 35.0, 5);
    // View 4: corners of two rows swapped (a mis-ordered detection).
    let n = PATTERN.0;
    let v = &mut views[4];
    for i in 0..n {
        v.swap(i, 2 * n + i);
    }
    // View 8: every corner displaced by 5 px in a random direction.
    let mut rng = Rng(99);
    for q in views[8].iter_mut() {
        let a = rng.range(0.0, std::f64::consts::TAU);
        q[0] += 5.0 * a.cos();
        q[1] += 5.0 * a.sin();
    }
    let cal = calibrate(
        &views,
        &board_points(PATTERN, SQUARE),
        (1280, 720),
        &CalibrationConfig::default(),
    )
    .unwrap();
    eprintln!("rejected {:?} view rms {:?}", cal.rejected, cal.view_rms_px);
    assert_eq!(cal.rejected, vec![4, 8]);
    assert!(cal.poses[4].is_none() && cal.poses[8].is_none());
    assert!(rel(cal.camera.intrinsics.fx, 1150.0) < 0.005);
    assert!(cal.rms_px < 0.2);
}

#[test]
fn too_few_views_is_an_error_naming_the_count() {
    let cam = true_camera();
    let (views, _) = synth_views(&cam, 2, 0.0, 35.0, 1);
    let e = calibrate(
        &views,
        &board_points(PATTERN, SQUARE),
        (1280, 720),
        &CalibrationConfig::default(),
    )
    .unwrap_err();
    match e {
        LaneError::Calibration(m) => assert!(m.contains("too few views") && m.contains('2'), "{m}"),
        other => panic!("wrong error {other:?}"),
    }
}

#[test]
fn parallel_boards_do_not_give_a_confident_camera() {
    let cam = true_camera();
    // Boards parallel to the image plane (tilt 0, only in-plane rotation).
    let (views, _) = synth_views(&cam, 8, 0.1, 0.0, 2);
    match calibrate(
        &views,
        &board_points(PATTERN, SQUARE),
        (1280, 720),
        &CalibrationConfig::default(),
    ) {
        Err(LaneError::Calibration(m)) => {
            eprintln!("parallel boards: {m}");
            assert!(m.contains("degenerate"), "{m}")
        }
        Err(other) => panic!("wrong error {other:?}"),
        Ok(cal) => assert!(!cal.converged, "converged to {:?}", cal.camera),
    }
}

#[test]
fn bad_corners_are_errors() {
    let cam = true_camera();
    let (mut views, _) = synth_views(&cam, 5, 0.0, 35.0, 4);
    let obj = board_points(PATTERN, SQUARE);
    let cfg = CalibrationConfig::default();
    views[2][7][1] = f64::NAN;
    assert!(matches!(
        calibrate(&views, &obj, (1280, 720), &cfg),
        Err(LaneError::Calibration(m)) if m.contains("view 2") && m.contains("non-finite")
    ));
    views[2].truncate(10);
    assert!(matches!(
        calibrate(&views, &obj, (1280, 720), &cfg),
        Err(LaneError::Calibration(m)) if m.contains("view 2")
    ));
    let bad = CalibrationConfig {
        min_views: 2,
        ..cfg
    };
    assert!(matches!(bad.validate(), Err(LaneError::InvalidConfig(_))));
}

#[test]
fn iteration_limit_is_a_status_not_a_panic() {
    let cam = true_camera();
    let (views, _) = synth_views(&cam, 10, 0.1, 35.0, 21);
    let cfg = CalibrationConfig {
        max_iter: 1,
        ..CalibrationConfig::default()
    };
    let cal = calibrate(&views, &board_points(PATTERN, SQUARE), (1280, 720), &cfg).unwrap();
    assert_eq!(cal.iterations, 1);
    assert!(!cal.converged);
    assert!(cal.rms_px.is_finite());
}

fn ground_board() -> Vec<[f64; 2]> {
    // 9×6 board of 30 mm squares, 0.35–0.50 m ahead, centred.
    let mut g = Vec::new();
    for j in 0..6 {
        for i in 0..9 {
            g.push([0.35 + 0.03 * f64::from(j), 0.12 - 0.03 * f64::from(i)]);
        }
    }
    g
}

fn check_mount(noise: f64, tol_deg: f64, tol_h: f64) {
    let cam = true_camera();
    let truth = CameraMount {
        x: 0.1,
        y: 0.01,
        height: 0.15,
        roll: 1f64.to_radians(),
        pitch: 20f64.to_radians(),
        yaw: (-2f64).to_radians(),
    };
    let g = ground_board();
    let mut rng = Rng(17);
    let px: Vec<[f64; 2]> = g
        .iter()
        .map(|p| {
            let q = truth.ground_to_pixel(&cam, p[0], p[1]).unwrap();
            assert!(
                q[0] > 0.0 && q[0] < 1280.0 && q[1] > 0.0 && q[1] < 720.0,
                "{q:?}"
            );
            [q[0] + noise * rng.gauss(), q[1] + noise * rng.gauss()]
        })
        .collect();
    let (m, h, rms) = ground_homography_from_board(&cam, &px, &g).unwrap();
    eprintln!(
        "noise {noise}: mount {m:?} rms {rms}; errors deg roll {} pitch {} yaw {} height mm {}",
        (m.roll - truth.roll).to_degrees(),
        (m.pitch - truth.pitch).to_degrees(),
        (m.yaw - truth.yaw).to_degrees(),
        (m.height - truth.height) * 1e3
    );
    for (a, b) in [
        (m.roll, truth.roll),
        (m.pitch, truth.pitch),
        (m.yaw, truth.yaw),
    ] {
        assert!((a - b).to_degrees().abs() < tol_deg, "{a} vs {b}");
    }
    assert!((m.height - truth.height).abs() < tol_h);
    assert!((m.x - truth.x).abs() < 10.0 * tol_h && (m.y - truth.y).abs() < 10.0 * tol_h);
    // The homography maps an ideal pixel of a ground point back onto it.
    let p = truth.ground_to_ideal_pixel(&cam, 0.5, 0.05).unwrap();
    let q = h * nalgebra::Vector3::new(p[0], p[1], 1.0);
    assert!((q.x / q.z - 0.5).abs() < 20.0 * tol_h && (q.y / q.z - 0.05).abs() < 20.0 * tol_h);
}

#[test]
fn mount_from_ground_board_exact() {
    check_mount(0.0, 1e-6, 1e-8);
}

#[test]
fn mount_from_ground_board_noisy() {
    check_mount(0.1, 0.2, 1e-3);
}

#[test]
fn mount_from_ground_board_bad_input() {
    let cam = true_camera();
    let g = ground_board();
    assert!(matches!(
        mount_from_ground_board(&cam, &[[1.0, 2.0]; 3], &g[..3]),
        Err(LaneError::Calibration(_))
    ));
    let mut px = vec![[600.0, 500.0]; g.len()];
    px[0][0] = f64::NAN;
    assert!(matches!(
        mount_from_ground_board(&cam, &px, &g),
        Err(LaneError::Calibration(_))
    ));
}

#[test]
fn matches_opencv_on_udacity_corners() {
    let text = include_str!("data/opencv_calibration.json");
    let v: serde_json::Value = serde_json::from_str(text).unwrap();
    let obj: Vec<[f64; 3]> = v["object_points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let a = p.as_array().unwrap();
            [
                a[0].as_f64().unwrap(),
                a[1].as_f64().unwrap(),
                a[2].as_f64().unwrap(),
            ]
        })
        .collect();
    let views: Vec<Vec<[f64; 2]>> = v["images"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|im| im["found"].as_bool().unwrap())
        .map(|im| {
            im["corners"]
                .as_array()
                .unwrap()
                .iter()
                .map(|c| [c[0].as_f64().unwrap(), c[1].as_f64().unwrap()])
                .collect()
        })
        .collect();
    let cv = &v["calibrate_camera"];
    let k = &cv["camera_matrix"];
    let cfg = CalibrationConfig {
        outlier_rms_factor: f64::INFINITY,
        ..CalibrationConfig::default()
    };
    let cal = calibrate(&views, &obj, (1280, 720), &cfg).unwrap();
    let c = cal.camera.intrinsics;
    let f = |r: usize, col: usize| k[r][col].as_f64().unwrap();
    eprintln!(
        "opencv fx {} fy {} cx {} cy {} rms {}; ours {c:?} {:?} rms {}",
        f(0, 0),
        f(1, 1),
        f(0, 2),
        f(1, 2),
        cv["rms"],
        cal.camera.distortion,
        cal.rms_px
    );
    assert_eq!(views.len(), 17);
    assert!(cal.rejected.is_empty());
    for (a, b) in [
        (c.fx, f(0, 0)),
        (c.fy, f(1, 1)),
        (c.cx, f(0, 2)),
        (c.cy, f(1, 2)),
    ] {
        // Issue: within 1 %; the same minimum is found, so much tighter holds.
        assert!(rel(a, b) < 0.01, "{a} vs {b}");
        assert!(rel(a, b) < 1e-5, "{a} vs {b}");
    }
    let dcv: Vec<f64> = cv["dist_coeffs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let d = cal.camera.distortion.to_array();
    for i in 0..5 {
        assert!(
            (d[i] - dcv[i]).abs() < 1e-4,
            "dist {i}: {} vs {}",
            d[i],
            dcv[i]
        );
    }
    assert!(cal.rms_px <= cv["rms"].as_f64().unwrap() + 0.1);
    assert!((cal.rms_px - cv["rms"].as_f64().unwrap()).abs() < 1e-6);

    // Undistorted positions of a 9 x 5 grid of pixels across the whole image
    // agree with cv2.undistortPoints (P = K, iterated to convergence) of
    // OpenCV's calibration within 1 px.
    let grid = &v["undistort_grid"];
    let mut worst = 0.0f64;
    for (p, u) in grid["points"]
        .as_array()
        .unwrap()
        .iter()
        .zip(grid["undistorted"].as_array().unwrap())
    {
        let px = [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()];
        let ours = cal.camera.undistort_pixel(px).unwrap();
        let d = (ours[0] - u[0].as_f64().unwrap()).hypot(ours[1] - u[1].as_f64().unwrap());
        worst = worst.max(d);
    }
    eprintln!("undistorted grid: largest difference {worst} px");
    assert!(worst <= 1.0, "undistorted grid differs by {worst} px");
}

#[test]
fn weakly_tilted_boards_still_calibrate() {
    // ±12° tilts with strong barrel distortion: the 5-unknown closed form tends
    // to fail here; the centred-principal-point fallback plus LM must not.
    let cam = true_camera();
    let (views, _) = synth_views(&cam, 8, 0.1, 12.0, 2);
    let cal = calibrate(
        &views,
        &board_points(PATTERN, SQUARE),
        (1280, 720),
        &CalibrationConfig::default(),
    )
    .unwrap();
    let k = cal.camera.intrinsics;
    assert!(cal.converged);
    assert!(
        rel(k.fx, 1150.0) < 0.005 && rel(k.fy, 1145.0) < 0.005,
        "{k:?}"
    );
    assert!(rel(k.cx, 665.0) < 0.01 && rel(k.cy, 388.0) < 0.01, "{k:?}");
}

/// Issue #7 end to end: our detector and our calibration on the 20 Udacity
/// photos against OpenCV's calibration of the same views without the 5
/// corners OpenCV failed to refine (left on its half-pixel grid; with them
/// its RMS is 1.10 px, without them 0.84 px). Undistorted positions agree
/// within 1 px wherever the boards were seen (the convex hull of all detected
/// corners). Beyond the hull, at the image corners, neither calibration is
/// determined by the photos: leaving out any one view moves OpenCV's own
/// answer there by up to `drop_one_view_spread_px.whole_image` (76 px), so
/// only the hull is a fair place to compare.
#[test]
fn detected_and_calibrated_end_to_end_like_opencv_where_boards_were_seen() {
    use lanekit::calib::chessboard::{find_chessboard_corners, ChessboardConfig};
    let v: serde_json::Value =
        serde_json::from_str(include_str!("data/opencv_calibration.json")).unwrap();
    let dir = format!(
        "{}/../data/udacity/CarND-Advanced-Lane-Lines/camera_cal",
        env!("CARGO_MANIFEST_DIR")
    );
    let mut views = Vec::new();
    for im in v["images"].as_array().unwrap() {
        let path = format!("{dir}/{}", im["file"].as_str().unwrap());
        let rgb =
            lanekit::warp::read_image(std::path::Path::new(&path), lanekit::ChannelOrder::Rgb)
                .unwrap();
        let gray = lanekit::color::to_gray(&rgb, lanekit::ChannelOrder::Rgb);
        if let Some(c) = find_chessboard_corners(&gray, &ChessboardConfig::default()).unwrap() {
            views.push(c);
        }
    }
    assert!(views.len() >= 17, "{} views", views.len());
    let cal = calibrate(
        &views,
        &board_points((9, 6), 1.0),
        (1280, 720),
        &CalibrationConfig::default(),
    )
    .unwrap();
    let r = &v["calibrate_camera_refined"];
    assert_eq!(r["dropped_corners"].as_array().unwrap().len(), 5);
    assert!(
        cal.rms_px <= r["rms"].as_f64().unwrap() + 0.1,
        "rms {}",
        cal.rms_px
    );
    let k = &r["camera_matrix"];
    let c = cal.camera.intrinsics;
    for (a, b) in [
        (c.fx, k[0][0].as_f64().unwrap()),
        (c.fy, k[1][1].as_f64().unwrap()),
        (c.cx, k[0][2].as_f64().unwrap()),
        (c.cy, k[1][2].as_f64().unwrap()),
    ] {
        assert!(rel(a, b) < 0.01, "{a} vs {b}");
    }
    let g = &r["grid"];
    let (mut inside_worst, mut outside_worst, mut n_inside) = (0.0f64, 0.0f64, 0);
    for ((p, inside), u) in g["points"]
        .as_array()
        .unwrap()
        .iter()
        .zip(g["inside"].as_array().unwrap())
        .zip(g["undistorted"].as_array().unwrap())
    {
        let px = [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()];
        let ours = cal.camera.undistort_pixel(px).unwrap();
        let d = (ours[0] - u[0].as_f64().unwrap()).hypot(ours[1] - u[1].as_f64().unwrap());
        if inside.as_bool().unwrap() {
            inside_worst = inside_worst.max(d);
            n_inside += 1;
        } else {
            outside_worst = outside_worst.max(d);
        }
    }
    eprintln!(
        "end to end: {n_inside} grid points inside the boards' hull, worst {inside_worst:.3} px; \
         outside {outside_worst:.2} px (OpenCV's own drop-one-view spread there: {} px)",
        v["drop_one_view_spread_px"]["whole_image"]
    );
    assert!(n_inside > 300, "{n_inside}");
    assert!(
        inside_worst <= 1.0,
        "undistorted grid differs by {inside_worst} px inside the hull"
    );
    // Outside the hull: no worse than OpenCV disagrees with itself.
    assert!(
        outside_worst
            <= v["drop_one_view_spread_px"]["whole_image"]
                .as_f64()
                .unwrap(),
        "{outside_worst}"
    );
}
