#![allow(clippy::unwrap_used)]
//! Camera model: analytic properties, camera_info YAML, and OpenCV parity
//! (fixtures written by scripts/fixtures/opencv_geometry.py).

use lanekit::camera::{CameraInfo, CameraIntrinsics, CameraModel, Distortion};
use lanekit::LaneError;

mod common;

fn strong_cam() -> CameraModel {
    common::udacity_camera()
}

#[test]
fn project_unproject_round_trip() {
    let cam = strong_cam();
    for &(x, y, z) in &[
        (0.0, 0.0, 1.0),
        (0.3, -0.2, 1.0),
        (-1.5, 0.7, 3.0),
        (0.01, 0.4, 0.9),
    ] {
        let px = cam.project([x, y, z]).unwrap();
        let ray = cam.unproject(px).unwrap();
        let n = (x * x + y * y + z * z).sqrt();
        for (a, b) in ray.iter().zip([x / n, y / n, z / n]) {
            assert!(
                (a - b).abs() < 1e-10,
                "{ray:?} vs {:?}",
                [x / n, y / n, z / n]
            );
        }
        let norm: f64 = ray.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!((norm - 1.0).abs() < 1e-14);
    }
}

#[test]
fn project_behind_camera_is_none() {
    let cam = strong_cam();
    assert!(cam.project([0.0, 0.0, 0.0]).is_none());
    assert!(cam.project([1.0, 0.0, -1.0]).is_none());
    assert!(cam.project([f64::NAN, 0.0, 1.0]).is_none());
}

#[test]
fn undistort_inverts_distort_over_the_image() {
    let cam = strong_cam();
    let k = cam.intrinsics;
    for iv in 0..=8 {
        for iu in 0..=8 {
            let u = f64::from(iu) * f64::from(k.width - 1) / 8.0;
            let v = f64::from(iv) * f64::from(k.height - 1) / 8.0;
            let ideal = cam.undistort_pixel([u, v]).unwrap();
            let back = cam.distort_pixel(ideal);
            assert!(
                (back[0] - u).abs() < 1e-8 && (back[1] - v).abs() < 1e-8,
                "{u},{v} -> {ideal:?} -> {back:?}"
            );
        }
    }
}

#[test]
fn undistort_reports_non_convergence() {
    // k1 strongly negative: distort(r) = r (1 − r²) has a maximum 2/(3√3) ≈ 0.385
    // at r = 1/√3; a distorted radius of 0.6 has no preimage.
    let cam = CameraModel::new(
        CameraIntrinsics::default(),
        Distortion {
            k1: -1.0,
            ..Distortion::default()
        },
    )
    .unwrap();
    match cam.undistort_normalized([0.6, 0.0]) {
        Err(LaneError::Numerical(_)) => {}
        other => panic!("expected Numerical, got {other:?}"),
    }
    assert!(matches!(
        cam.undistort_normalized([f64::NAN, 0.0]),
        Err(LaneError::Geometry(_))
    ));
    // Inside the invertible region it converges.
    let x = cam.undistort_normalized([0.3, 0.0]).unwrap();
    assert!((x[0] * (1.0 - x[0] * x[0]) - 0.3).abs() < 1e-12);
}

#[test]
fn validation_rejects_bad_intrinsics() {
    assert!(CameraModel::pinhole(0, 480, 300.0, 300.0, 320.0, 240.0).is_err());
    assert!(CameraModel::pinhole(640, 480, -300.0, 300.0, 320.0, 240.0).is_err());
    assert!(CameraModel::pinhole(640, 480, f64::NAN, 300.0, 320.0, 240.0).is_err());
    assert!(CameraModel::new(
        CameraIntrinsics::default(),
        Distortion {
            k2: f64::INFINITY,
            ..Distortion::default()
        }
    )
    .is_err());
}

#[test]
fn scaled_intrinsics_follow_half_pixel_convention() {
    let cam = strong_cam();
    let s = cam.scaled(640, 480).unwrap();
    let (sx, sy) = (0.5, 480.0 / 720.0);
    assert!((s.intrinsics.fx - 1156.94 * sx).abs() < 1e-12);
    assert!((s.intrinsics.fy - 1152.13 * sy).abs() < 1e-12);
    assert!((s.intrinsics.cx - ((665.95 + 0.5) * sx - 0.5)).abs() < 1e-12);
    assert!((s.intrinsics.cy - ((388.79 + 0.5) * sy - 0.5)).abs() < 1e-12);
    // Property: a 3-D point projects to the resized pixel given by the resize
    // mapping dst = (src + 0.5) s − 0.5.
    let p = [0.4, -0.1, 2.0];
    let a = cam.project(p).unwrap();
    let b = s.project(p).unwrap();
    assert!((b[0] - ((a[0] + 0.5) * sx - 0.5)).abs() < 1e-9);
    assert!((b[1] - ((a[1] + 0.5) * sy - 0.5)).abs() < 1e-9);
    assert!(cam.scaled(0, 10).is_err());
}

#[test]
fn camera_info_round_trip_is_bit_exact() {
    let cam = strong_cam();
    let text = cam.to_camera_info_yaml("front camera");
    let back = CameraModel::from_camera_info_yaml(&text).unwrap();
    assert_eq!(back, cam);
    let info = CameraInfo::from_yaml(&text).unwrap();
    assert_eq!(info.camera_name, "front camera");
    assert_eq!(info.distortion_model, "plumb_bob");
    assert_eq!(info.projection[0], cam.intrinsics.fx);
    // Through a file.
    let dir = std::env::temp_dir().join(format!("lanekit-caminfo-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("cam.yaml");
    cam.save_camera_info(&path, "cam0").unwrap();
    assert_eq!(CameraModel::load_camera_info(&path).unwrap(), cam);
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(matches!(
        CameraModel::load_camera_info(dir.join("missing.yaml")),
        Err(LaneError::Io(_))
    ));
}

/// A camera_info file in the exact layout `camera_calibration` writes (ROS
/// wiki example for a narrow stereo camera), plus comments, quotes and a
/// `data` list wrapped over lines as hand-edited files often have.
const ROS_YAML: &str = "# calibrated 2019-04-01 with camera_calibration
image_width: 640
image_height: 480
camera_name: 'narrow_stereo/left'   # quoted name
camera_matrix:
  rows: 3
  cols: 3
  data: [ 423.68, 0.        , 321.18,
          0.        , 423.68, 236.92,
          0.        , 0.        , 1.        ]
distortion_model: \"plumb_bob\"
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.326, 0.10, 0.00046, -0.00072, 0.]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1., 0., 0., 0., 1., 0., 0., 0., 1.]
projection_matrix:
  rows: 3
  cols: 4
  data: [ 323.53, 0., 313.42, 0., 0., 367.69, 234.50, 0., 0., 0., 1., 0.]
";

#[test]
fn camera_info_parses_real_world_text() {
    let info = CameraInfo::from_yaml(ROS_YAML).unwrap();
    let k = info.camera.intrinsics;
    assert_eq!((k.width, k.height), (640, 480));
    assert_eq!(
        (k.fx, k.fy, k.cx, k.cy, k.skew),
        (423.68, 423.68, 321.18, 236.92, 0.0)
    );
    assert_eq!(
        info.camera.distortion.to_array(),
        [-0.326, 0.10, 0.00046, -0.00072, 0.0]
    );
    assert_eq!(info.camera_name, "narrow_stereo/left");
    assert_eq!(info.projection[2], 313.42);
    assert_eq!(info.projection[5], 367.69);
    // CRLF line ends and a block-style data list are accepted too.
    let crlf = ROS_YAML.replace('\n', "\r\n");
    assert_eq!(CameraInfo::from_yaml(&crlf).unwrap(), info);
    let block = ROS_YAML.replace(
        "  data: [-0.326, 0.10, 0.00046, -0.00072, 0.]",
        "  data:\n  - -0.326\n  - 0.10\n  - 0.00046\n  - -0.00072\n  - 0.",
    );
    assert_eq!(CameraInfo::from_yaml(&block).unwrap().camera, info.camera);
}

#[test]
fn camera_info_rejects_malformed_text() {
    let missing = ROS_YAML.replace("image_width: 640\n", "");
    assert!(matches!(
        CameraInfo::from_yaml(&missing),
        Err(LaneError::Io(_))
    ));
    let unterminated = ROS_YAML.replace("0.        , 0.        , 1.        ]", "0., 0., 1.");
    assert!(CameraInfo::from_yaml(&unterminated).is_err());
    let bad_num = ROS_YAML.replace("423.68, 0.        , 321.18", "423.68, zero, 321.18");
    assert!(matches!(
        CameraInfo::from_yaml(&bad_num),
        Err(LaneError::Io(_))
    ));
    let wrong_count = ROS_YAML.replace(
        "  cols: 5\n  data: [-0.326, 0.10,",
        "  cols: 5\n  data: [0.10,",
    );
    assert!(CameraInfo::from_yaml(&wrong_count).is_err());
    let fisheye = ROS_YAML.replace("\"plumb_bob\"", "equidistant");
    assert!(matches!(
        CameraInfo::from_yaml(&fisheye),
        Err(LaneError::InvalidConfig(_))
    ));
    let neg_f = ROS_YAML.replace("[ 423.68,", "[ -423.68,");
    assert!(matches!(
        CameraInfo::from_yaml(&neg_f),
        Err(LaneError::InvalidConfig(_))
    ));
    assert!(CameraInfo::from_yaml("").is_err());
    assert!(CameraInfo::from_yaml("\u{0}\u{1}: [").is_err());
}

// ---- OpenCV parity (scripts/fixtures/opencv_geometry.py, opencv-python-headless 5.1.0.95) ----

fn fixture() -> serde_json::Value {
    serde_json::from_str(include_str!("data/opencv_geometry.json")).unwrap()
}

fn camera_from(k: &serde_json::Value, d: &serde_json::Value, w: u32, h: u32) -> CameraModel {
    let k: Vec<Vec<f64>> = serde_json::from_value(k.clone()).unwrap();
    let d: Vec<f64> = serde_json::from_value(d.clone()).unwrap();
    CameraModel::new(
        CameraIntrinsics {
            fx: k[0][0],
            fy: k[1][1],
            cx: k[0][2],
            cy: k[1][2],
            skew: k[0][1],
            width: w,
            height: h,
        },
        Distortion::from_array([d[0], d[1], d[2], d[3], d[4]]),
    )
    .unwrap()
}

#[test]
fn undistort_points_parity_with_opencv() {
    let fx = fixture();
    let u = &fx["undistort_points"];
    let cam = camera_from(&u["K"], &u["D"], 1280, 720);
    let px: Vec<[f64; 2]> = serde_json::from_value(u["pixels"].clone()).unwrap();
    let cv: Vec<[f64; 2]> = serde_json::from_value(u["undistorted"].clone()).unwrap();
    assert_eq!(px.len(), 63);
    let mut worst: f64 = 0.0;
    for (p, c) in px.iter().zip(&cv) {
        let ours = cam.undistort_pixel(*p).unwrap();
        let e = (ours[0] - c[0]).abs().max((ours[1] - c[1]).abs());
        worst = worst.max(e);
        assert!(e <= 1e-6, "{p:?}: ours {ours:?} cv {c:?}");
    }
    println!("undistortPoints parity: max error {worst:.3e} px");
    // The default OpenCV criteria (5 iterations) are far from converged at the
    // corners of this strong lens: the fixture must hold the converged values.
    let cv5: Vec<[f64; 2]> =
        serde_json::from_value(u["undistorted_default_criteria"].clone()).unwrap();
    let gap = cv
        .iter()
        .zip(&cv5)
        .map(|(a, b)| (a[0] - b[0]).abs().max((a[1] - b[1]).abs()))
        .fold(0.0, f64::max);
    assert!(gap > 0.01, "default criteria already converged? {gap}");
}

#[test]
fn project_points_parity_with_opencv() {
    let fx = fixture();
    let p = &fx["project_points"];
    let cam = camera_from(&p["K"], &p["D"], 1280, 720);
    let r: Vec<Vec<f64>> = serde_json::from_value(p["R"].clone()).unwrap();
    let t: Vec<f64> = serde_json::from_value(p["tvec"].clone()).unwrap();
    let obj: Vec<[f64; 3]> = serde_json::from_value(p["object"].clone()).unwrap();
    let cv: Vec<[f64; 2]> = serde_json::from_value(p["pixels"].clone()).unwrap();
    let mut worst: f64 = 0.0;
    for (o, c) in obj.iter().zip(&cv) {
        let pc: Vec<f64> = (0..3)
            .map(|i| r[i][0] * o[0] + r[i][1] * o[1] + r[i][2] * o[2] + t[i])
            .collect();
        let ours = cam.project([pc[0], pc[1], pc[2]]).unwrap();
        let e = (ours[0] - c[0]).abs().max((ours[1] - c[1]).abs());
        worst = worst.max(e);
        assert!(e <= 1e-6, "{o:?}: ours {ours:?} cv {c:?}");
    }
    println!("projectPoints parity: max error {worst:.3e} px");
}

#[test]
fn camera_info_rows_times_cols_cannot_overflow() {
    // Found by `make fuzz` (camera-yaml): rows x cols from the file were
    // multiplied unchecked, a panic ("attempt to multiply with overflow")
    // in debug builds and a wrong comparison in release builds.
    let text = "image_width: 640\nimage_height: 480\ncamera_matrix:\n  rows: 4294967296\n  cols: 4294967296\n  data: [400, 0, 320, 0, 400, 240, 0, 0, 1]\n";
    match lanekit::camera::CameraInfo::from_yaml(text) {
        Err(lanekit::LaneError::Io(m)) => assert!(m.contains("4294967296x4294967296"), "{m}"),
        other => panic!("expected an Io error, got {other:?}"),
    }
}
