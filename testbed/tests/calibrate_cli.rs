//! `testbed calibrate` end to end on the Udacity chessboard photos, against
//! OpenCV 5.1's `calibrateCamera` on the same photos (the fixture written by
//! `scripts/fixtures/opencv_calibration.py`).
#![allow(clippy::unwrap_used)]

use std::process::Command;

use serde_json::Value;

fn root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

#[test]
fn calibrates_the_udacity_photos_like_opencv() {
    let dir = root().join("data/udacity/CarND-Advanced-Lane-Lines/camera_cal");
    let mut images: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "jpg"))
        .collect();
    images.sort();
    assert_eq!(images.len(), 20);
    let tmp = tempfile::tempdir().unwrap();
    let yaml = tmp.path().join("camera.yaml");
    let out = Command::new(env!("CARGO_BIN_EXE_testbed"))
        .args([
            "--json",
            "calibrate",
            "--pattern",
            "9x6",
            "--square",
            "0.025",
            "--out",
        ])
        .arg(&yaml)
        .args(&images)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let fixture: Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("lanekit/tests/data/opencv_calibration.json"))
            .unwrap(),
    )
    .unwrap();
    let cv = &fixture["calibrate_camera"];
    let k = &cv["camera_matrix"];
    // Boards on the 17 photos OpenCV finds, none elsewhere.
    let used: Vec<&str> = v["views"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w["image"].as_str().unwrap())
        .collect();
    assert_eq!(used.len(), 17);
    for f in fixture["found_files"].as_array().unwrap() {
        let f = f.as_str().unwrap();
        assert!(used.iter().any(|u| u.ends_with(f)), "{f} not used");
    }
    for (ours, theirs) in [
        ("fx", k[0][0].as_f64().unwrap()),
        ("fy", k[1][1].as_f64().unwrap()),
        ("cx", k[0][2].as_f64().unwrap()),
        ("cy", k[1][2].as_f64().unwrap()),
    ] {
        let x = v[ours].as_f64().unwrap();
        assert!(
            (x - theirs).abs() <= 0.01 * theirs,
            "{ours}: {x} against OpenCV {theirs}"
        );
    }
    let rms = v["rms_px"].as_f64().unwrap();
    assert!(rms <= cv["rms"].as_f64().unwrap() + 0.1, "RMS {rms}");
    assert_eq!(v["converged"], true);
    // The YAML is ROS camera_info that lanekit reads back.
    let info =
        lanekit::camera::CameraInfo::from_yaml(&std::fs::read_to_string(&yaml).unwrap()).unwrap();
    let i = info.camera.intrinsics;
    assert_eq!((i.width, i.height), (1280, 720));
    assert!((i.fx - v["fx"].as_f64().unwrap()).abs() < 1e-9);
}

#[test]
fn no_board_and_bad_pattern_are_clear_errors() {
    let road =
        root().join("data/udacity/CarND-Advanced-Lane-Lines/test_images/straight_lines1.jpg");
    let run = |args: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_testbed"))
            .arg("calibrate")
            .args(args)
            .output()
            .unwrap();
        assert!(!o.status.success());
        String::from_utf8_lossy(&o.stderr).to_string()
    };
    let road = road.to_str().unwrap();
    let e = run(&[road, road]);
    assert!(e.contains("view"), "{e}");
    let e = run(&["--pattern", "9by6", road]);
    assert!(e.contains("--pattern"), "{e}");
    let e = run(&["--square=-1", road]);
    assert!(e.contains("--square"), "{e}");
}
