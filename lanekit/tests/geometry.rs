#![allow(clippy::unwrap_used)]
//! Geometry: mounting, ground mapping, bird's-eye grid, 4-point homography.

use lanekit::camera::{CameraIntrinsics, CameraModel, Distortion};
use lanekit::geometry::{
    ground_homography, perspective_transform, rotation_matrix_2d, BirdsEyeGrid, CameraMount,
};
use lanekit::LaneError;
use nalgebra::Vector3;

fn cam() -> CameraModel {
    CameraModel::new(
        CameraIntrinsics {
            fx: 400.0,
            fy: 410.0,
            cx: 319.5,
            cy: 239.5,
            skew: 0.0,
            width: 640,
            height: 480,
        },
        Distortion {
            k1: -0.12,
            k2: 0.02,
            p1: 0.001,
            p2: -0.0005,
            k3: 0.0,
        },
    )
    .unwrap()
}

fn mount() -> CameraMount {
    CameraMount {
        x: 1.2,
        y: 0.1,
        height: 1.3,
        roll: 0.02,
        pitch: 0.15,
        yaw: -0.03,
    }
}

#[test]
fn rotation_is_orthonormal_and_pitch_looks_down() {
    let (r, t) = mount().camera_to_vehicle();
    assert!((r.transpose() * r - nalgebra::Matrix3::identity()).norm() < 1e-14);
    assert!((r.determinant() - 1.0).abs() < 1e-14);
    assert_eq!(t, Vector3::new(1.2, 0.1, 1.3));
    // Optical axis of a pitched-down camera points down (negative z) by sin(pitch).
    let m = CameraMount {
        pitch: 0.2,
        roll: 0.0,
        yaw: 0.0,
        ..mount()
    };
    let (r, _) = m.camera_to_vehicle();
    let axis = r * Vector3::new(0.0, 0.0, 1.0);
    assert!((axis - Vector3::new(0.2f64.cos(), 0.0, -(0.2f64).sin())).norm() < 1e-14);
    // Positive yaw looks left.
    let m = CameraMount {
        yaw: 0.3,
        pitch: 0.0,
        roll: 0.0,
        ..mount()
    };
    let axis = m.camera_to_vehicle().0 * Vector3::new(0.0, 0.0, 1.0);
    assert!(axis.y > 0.0 && (axis.y - 0.3f64.sin()).abs() < 1e-14);
}

#[test]
fn level_camera_ground_point_analytic() {
    // Level pinhole camera h above the ground: ground point x ahead projects to
    // v = cy + fy h / (x − x_cam), u = cx − fx (y − y_cam)/(x − x_cam).
    let c = CameraModel::pinhole(640, 480, 500.0, 500.0, 320.0, 240.0).unwrap();
    let m = CameraMount {
        x: 0.5,
        y: 0.2,
        height: 1.5,
        roll: 0.0,
        pitch: 0.0,
        yaw: 0.0,
    };
    let px = m.ground_to_pixel(&c, 10.5, 1.2).unwrap();
    assert!((px[1] - (240.0 + 500.0 * 1.5 / 10.0)).abs() < 1e-9);
    assert!((px[0] - (320.0 - 500.0 * 1.0 / 10.0)).abs() < 1e-9);
    let g = m.pixel_to_ground(&c, px).unwrap();
    assert!((g[0] - 10.5).abs() < 1e-9 && (g[1] - 1.2).abs() < 1e-9);
    // A pixel on the horizon row or above it never meets the ground.
    assert!(m.pixel_to_ground(&c, [320.0, 240.0]).is_none());
    assert!(m.pixel_to_ground(&c, [100.0, 10.0]).is_none());
    // Behind the camera: no projection.
    assert!(m.ground_to_pixel(&c, 0.0, 0.0).is_none());
}

#[test]
fn ground_pixel_round_trip_with_distortion() {
    let (c, m) = (cam(), mount());
    for &(x, y) in &[(4.0, 0.0), (6.0, 1.5), (12.0, -2.0), (30.0, 0.5)] {
        let px = m.ground_to_pixel(&c, x, y).unwrap();
        let g = m.pixel_to_ground(&c, px).unwrap();
        assert!(
            (g[0] - x).abs() < 1e-7 && (g[1] - y).abs() < 1e-7,
            "{x},{y} -> {px:?} -> {g:?}"
        );
    }
}

#[test]
fn sky_pose_never_meets_the_ground() {
    // Camera pitched up 40°: the vertical half field of view is atan(240/320) = 36.9°,
    // so every pixel looks above the horizon.
    let c = CameraModel::pinhole(640, 480, 320.0, 320.0, 319.5, 239.5).unwrap();
    let m = CameraMount {
        pitch: -0.7,
        roll: 0.0,
        yaw: 0.0,
        ..mount()
    };
    for v in [0.0, 240.0, 479.0] {
        for u in [0.0, 320.0, 639.0] {
            assert!(m.pixel_to_ground(&c, [u, v]).is_none());
        }
    }
    let h = ground_homography(&c, &m).unwrap();
    let w = h * Vector3::new(320.0, 479.0, 1.0);
    assert!(w.z <= 0.0, "bottom pixel of a sky camera must have w <= 0");
}

#[test]
fn ground_homography_matches_ray_casting() {
    let c = cam();
    let m = mount();
    let ideal = CameraModel {
        distortion: Distortion::default(),
        ..c
    };
    let h = ground_homography(&c, &m).unwrap();
    assert!((h[(2, 2)].abs() - 1.0).abs() < 1e-12);
    for &(u, v) in &[(320.0, 400.0), (10.0, 470.0), (600.0, 300.0)] {
        let p = h * Vector3::new(u, v, 1.0);
        assert!(p.z > 0.0);
        let g = m.ideal_pixel_to_ground(&c, [u, v]).unwrap();
        let g2 = m.pixel_to_ground(&ideal, [u, v]).unwrap();
        assert!((p.x / p.z - g[0]).abs() < 1e-9 && (p.y / p.z - g[1]).abs() < 1e-9);
        assert!((g2[0] - g[0]).abs() < 1e-9 && (g2[1] - g[1]).abs() < 1e-9);
        // And back.
        let back = m.ground_to_ideal_pixel(&c, g[0], g[1]).unwrap();
        assert!((back[0] - u).abs() < 1e-7 && (back[1] - v).abs() < 1e-7);
    }
    let bad = CameraMount {
        height: 0.0,
        ..mount()
    };
    assert!(matches!(
        ground_homography(&c, &bad),
        Err(LaneError::InvalidConfig(_))
    ));
}

#[test]
fn grid_layout_and_round_trip() {
    let g = BirdsEyeGrid {
        x_near: 2.0,
        x_far: 22.0,
        y_left: 3.0,
        y_right: -3.0,
        px_per_m: 20.0,
    };
    g.validate().unwrap();
    assert_eq!((g.width(), g.height()), (120, 400));
    // Top-left pixel centre: half a cell inside the far-left corner.
    assert_eq!(g.pixel_to_ground(0.0, 0.0), [22.0 - 0.025, 3.0 - 0.025]);
    // Bottom-right pixel centre: half a cell inside the near-right corner.
    let br = g.pixel_to_ground(119.0, 399.0);
    assert!((br[0] - 2.025).abs() < 1e-12 && (br[1] + 2.975).abs() < 1e-12);
    let p = g.ground_to_pixel(7.3, -1.1);
    let back = g.pixel_to_ground(p[0], p[1]);
    assert!((back[0] - 7.3).abs() < 1e-12 && (back[1] + 1.1).abs() < 1e-12);
    let m = g.pixel_to_ground_matrix() * Vector3::new(p[0], p[1], 1.0);
    assert!((m.x - 7.3).abs() < 1e-12 && (m.y + 1.1).abs() < 1e-12);
    for bad in [
        BirdsEyeGrid { x_far: 1.0, ..g },
        BirdsEyeGrid { y_left: -4.0, ..g },
        BirdsEyeGrid { px_per_m: 0.0, ..g },
        BirdsEyeGrid {
            px_per_m: f64::NAN,
            ..g
        },
        BirdsEyeGrid { px_per_m: 1e6, ..g },
    ] {
        assert!(bad.validate().is_err(), "{bad:?}");
    }
}

#[test]
fn perspective_transform_maps_the_points() {
    let src = [
        [585.0, 455.0],
        [705.0, 455.0],
        [1130.0, 720.0],
        [190.0, 720.0],
    ];
    let dst = [[300.0, 0.0], [980.0, 0.0], [980.0, 720.0], [300.0, 720.0]];
    let h = perspective_transform(&src, &dst).unwrap();
    assert_eq!(h[(2, 2)], 1.0);
    for (s, d) in src.iter().zip(&dst) {
        let p = h * Vector3::new(s[0], s[1], 1.0);
        assert!((p.x / p.z - d[0]).abs() < 1e-9 && (p.y / p.z - d[1]).abs() < 1e-9);
    }
}

#[test]
fn perspective_transform_rejects_degenerate_points() {
    let good = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
    let collinear = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [0.0, 1.0]];
    let repeated = [[0.0, 0.0], [0.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
    let nan = [[0.0, 0.0], [1.0, f64::NAN], [1.0, 1.0], [0.0, 1.0]];
    for bad in [collinear, repeated, nan] {
        assert!(matches!(
            perspective_transform(&bad, &good),
            Err(LaneError::Geometry(_))
        ));
        assert!(matches!(
            perspective_transform(&good, &bad),
            Err(LaneError::Geometry(_))
        ));
    }
}

#[test]
fn rotation_matrix_rotates_counter_clockwise_on_screen() {
    // With v down, a counter-clockwise rotation by 90° about the origin moves the
    // pixel to the right of the centre (u = 1) to above it (v = −1).
    let m = rotation_matrix_2d([0.0, 0.0], 90.0, 1.0);
    let p = m * Vector3::new(1.0, 0.0, 1.0);
    assert!((p.x).abs() < 1e-15 && (p.y + 1.0).abs() < 1e-15);
    // The centre is fixed.
    let m = rotation_matrix_2d([319.5, 239.5], 10.0, 1.3);
    let c = m * Vector3::new(319.5, 239.5, 1.0);
    assert!((c.x - 319.5).abs() < 1e-12 && (c.y - 239.5).abs() < 1e-12);
}

// ---- OpenCV parity (scripts/fixtures/opencv_geometry.py, opencv-python-headless 5.1.0.95) ----

fn fixture() -> serde_json::Value {
    serde_json::from_str(include_str!("data/opencv_geometry.json")).unwrap()
}

#[test]
fn perspective_transform_parity_with_opencv() {
    let fx = fixture();
    for case in fx["perspective_transform"].as_array().unwrap() {
        let pts = |k: &str| -> [[f64; 2]; 4] {
            let v: Vec<[f64; 2]> = serde_json::from_value(case[k].clone()).unwrap();
            [v[0], v[1], v[2], v[3]]
        };
        let hcv: Vec<Vec<f64>> = serde_json::from_value(case["H"].clone()).unwrap();
        let hex: Vec<Vec<f64>> = serde_json::from_value(case["H_exact"].clone()).unwrap();
        let cv_err = case["cv_rel_error_vs_exact"].as_f64().unwrap();
        let h = perspective_transform(&pts("src"), &pts("dst")).unwrap();
        let scale = hex.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        // OpenCV 5.1 is itself up to ~2e-7 relative off the exact solution of its
        // system for the badly conditioned random sets; to 1e-9 where it is exact.
        let tol_cv = 1e-9f64.max(2.0 * cv_err);
        for i in 0..3 {
            for j in 0..3 {
                let e_ex = (h[(i, j)] - hex[i][j]).abs() / scale;
                assert!(
                    e_ex <= 1e-12,
                    "H[{i}][{j}] {} vs exact {} (rel {e_ex:e})",
                    h[(i, j)],
                    hex[i][j]
                );
                let e = (h[(i, j)] - hcv[i][j]).abs() / scale;
                assert!(
                    e <= tol_cv,
                    "H[{i}][{j}] {} vs cv {} (rel {e:e})",
                    h[(i, j)],
                    hcv[i][j]
                );
            }
        }
    }
    // At least the well-conditioned cases hold the 1e-9 bound against OpenCV itself.
    let tight = fx["perspective_transform"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["cv_rel_error_vs_exact"].as_f64().unwrap() < 1e-12)
        .count();
    assert!(tight >= 2);
}

#[test]
fn rotation_matrix_parity_with_opencv() {
    let fx = fixture();
    for case in fx["rotation_matrix_2d"].as_array().unwrap() {
        let c: [f64; 2] = serde_json::from_value(case["center"].clone()).unwrap();
        let m = rotation_matrix_2d(
            c,
            case["angle_deg"].as_f64().unwrap(),
            case["scale"].as_f64().unwrap(),
        );
        let mcv: Vec<Vec<f64>> = serde_json::from_value(case["M"].clone()).unwrap();
        for i in 0..2 {
            for j in 0..3 {
                assert!(
                    (m[(i, j)] - mcv[i][j]).abs() <= 1e-12,
                    "{case}: M[{i}][{j}] {} vs {}",
                    m[(i, j)],
                    mcv[i][j]
                );
            }
        }
    }
}

#[test]
fn mount_projection_parity_with_opencv() {
    let fx = fixture();
    let mp = &fx["mount_projection"];
    let k: Vec<Vec<f64>> = serde_json::from_value(mp["K"].clone()).unwrap();
    let d: Vec<f64> = serde_json::from_value(mp["D"].clone()).unwrap();
    let c = CameraModel::new(
        CameraIntrinsics {
            fx: k[0][0],
            fy: k[1][1],
            cx: k[0][2],
            cy: k[1][2],
            skew: k[0][1],
            width: 640,
            height: 480,
        },
        Distortion::from_array([d[0], d[1], d[2], d[3], d[4]]),
    )
    .unwrap();
    for case in mp["cases"].as_array().unwrap() {
        let m = &case["mount"];
        let mount = CameraMount {
            x: m["x"].as_f64().unwrap(),
            y: m["y"].as_f64().unwrap(),
            height: m["height"].as_f64().unwrap(),
            roll: m["roll"].as_f64().unwrap(),
            pitch: m["pitch"].as_f64().unwrap(),
            yaw: m["yaw"].as_f64().unwrap(),
        };
        let ground: Vec<[f64; 2]> = serde_json::from_value(case["ground"].clone()).unwrap();
        let px: Vec<[f64; 2]> = serde_json::from_value(case["pixels"].clone()).unwrap();
        for (g, p) in ground.iter().zip(&px) {
            let ours = mount.ground_to_pixel(&c, g[0], g[1]).unwrap();
            assert!(
                (ours[0] - p[0]).abs() <= 1e-6 && (ours[1] - p[1]).abs() <= 1e-6,
                "{g:?}: {ours:?} vs {p:?}"
            );
            // And back to the ground through the iterative undistortion.
            let back = mount.pixel_to_ground(&c, *p).unwrap();
            assert!((back[0] - g[0]).abs() <= 1e-6 && (back[1] - g[1]).abs() <= 1e-6);
        }
    }
}
