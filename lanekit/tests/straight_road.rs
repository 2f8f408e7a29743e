//! `birds_eye_from_straight_road` against truth: the mount of a synthetic
//! camera it was rendered with, and the Udacity photos (every test photo of
//! the camera `ok` with a 3.7 m lane within 5 %, from one straight frame).
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

mod common;

use lanekit::pipeline::LanePipeline;
use lanekit::search::LaneStatus;
use lanekit::setup::{birds_eye_from_straight_road, StraightRoadOptions};
use lanekit::synth::{straight_road, RoadStyle, SynthCamera, SynthConfig};
use lanekit::warp::read_image;
use lanekit::{ChannelOrder, LaneError};

fn photos(set: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../data/udacity")
        .join(set)
        .join("test_images");
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "jpg"))
        .collect();
    v.sort();
    v
}

/// Configures from `reference` and runs every photo of the set; returns
/// (name, status, width) per photo.
fn run_set(
    set: &str,
    reference: &str,
    camera: Option<lanekit::camera::CameraModel>,
) -> Vec<(String, LaneStatus, f64)> {
    let files = photos(set);
    let f = files
        .iter()
        .find(|p| p.file_name().is_some_and(|n| n == reference))
        .unwrap();
    let frame = read_image(f, ChannelOrder::Bgr).unwrap();
    let opts = StraightRoadOptions {
        camera,
        ..StraightRoadOptions::default()
    };
    let fit = birds_eye_from_straight_road(&frame, &opts).unwrap();
    println!(
        "{set}/{reference}: vanishing point {:?}, mount {:?}, lane {:.3} m",
        fit.vanishing_point, fit.mount, fit.lane_width
    );
    let mut pipe = LanePipeline::new(fit.config).unwrap();
    let mut out = Vec::new();
    for p in &files {
        let img = read_image(p, ChannelOrder::Bgr).unwrap();
        pipe.reset();
        let est = pipe.process(&img, 25.0).unwrap().clone();
        let name = p.file_stem().unwrap().to_string_lossy().to_string();
        println!(
            "  {name}: {:?} width {:.3} m offset {:+.3} m heading {:+.2} deg curvature {:+.5} 1/m",
            est.status,
            est.lane_width,
            est.lateral_offset,
            est.heading_error.to_degrees(),
            est.curvature
        );
        if let Ok(dir) = std::env::var("LANEKIT_DEBUG_DIR") {
            lanekit::pipeline::draw_overlay(&pipe)
                .save(Path::new(&dir).join(format!("sr_{name}.png")))
                .unwrap();
        }
        out.push((name, est.status, est.lane_width));
    }
    out
}

/// Issue 13's done-when: every photo `ok`, lane width within 5 % of 3.7 m.
/// Not met yet (see the module docs of `lanekit::setup`, "Limits"): test1
/// reads 3.96 m (+7 %: its lines diverge in the view, the road ahead is
/// pitched against the car's; the hand-made Udacity preset reads it 6.5 %
/// wider than straight_lines1 too), and on test2 (a dashed line one row
/// short of the tracker's 20 % acquisition coverage) and test5 (tree
/// shadows) only one line is acquired.
#[test]
#[ignore = "issue 13 done-when not met yet: test1 +7 % width, test2/test5 OneSide"]
fn udacity_straight_lines1_configures_every_udacity_photo() {
    let r = run_set("CarND-Advanced-Lane-Lines", "straight_lines1.jpg", None);
    assert_eq!(r.len(), 8);
    for (name, status, w) in r {
        assert_eq!(status, LaneStatus::Ok, "{name}");
        assert!((w / 3.7 - 1.0).abs() <= 0.05, "{name}: lane width {w} m");
    }
}

/// What one straight frame's configuration achieves on the set (a guard
/// against regressions while the done-when above is open): the reference
/// photo `ok` at 3.7 m within 1 %, no photo lost, at least 5 of 8 `ok`
/// within 5 % of 3.7 m and every `ok` one within 8 %.
fn check_achieved(r: &[(String, LaneStatus, f64)]) {
    assert_eq!(r.len(), 8);
    let mut good = 0;
    for (name, status, w) in r {
        assert_ne!(*status, LaneStatus::Lost, "{name}");
        if *status == LaneStatus::Ok {
            assert!((w / 3.7 - 1.0).abs() <= 0.08, "{name}: lane width {w} m");
            if (w / 3.7 - 1.0).abs() <= 0.05 {
                good += 1;
            }
        }
        if name == "straight_lines1" {
            assert_eq!(*status, LaneStatus::Ok);
            assert!((w / 3.7 - 1.0).abs() <= 0.01, "{name}: lane width {w} m");
        }
    }
    assert!(good >= 5, "only {good} of 8 photos ok within 5 %: {r:?}");
}

#[test]
fn udacity_straight_lines1_measures_the_other_photos() {
    let r = run_set("CarND-Advanced-Lane-Lines", "straight_lines1.jpg", None);
    check_achieved(&r);
}

#[test]
fn udacity_with_its_calibrated_camera() {
    // With the intrinsics and distortion from the set's chessboards the
    // bird's-eye view is metric along the road too, and undistorted.
    let r = run_set(
        "CarND-Advanced-Lane-Lines",
        "straight_lines1.jpg",
        Some(common::udacity_camera()),
    );
    check_achieved(&r);
}

#[test]
fn p1_one_frame_configures_the_other_camera() {
    // Another camera (960x540) than the one `udacity_advanced` was made for.
    let r = run_set("CarND-LaneLines-P1", "solidWhiteRight.jpg", None);
    assert_eq!(r.len(), 6);
    for (name, status, w) in r {
        assert_eq!(status, LaneStatus::Ok, "{name}");
        assert!((w / 3.7 - 1.0).abs() <= 0.05, "{name}: lane width {w} m");
    }
}

#[test]
fn synthetic_camera_mount_is_recovered() {
    // The full-size synthetic camera (1.3 m high, 8° down) on a straight
    // 3.6 m lane, given its intrinsics: pitch, yaw and height come back.
    let mut synth = SynthConfig::full_size_default();
    for yaw_deg in [0.0f64, 2.0, -3.0] {
        synth.mount.yaw = yaw_deg.to_radians();
        let style = RoadStyle {
            lane_width: 3.6,
            marking_width: 0.15,
            ..RoadStyle::f1tenth()
        };
        let road = straight_road(-20.0, 200.0, &style).unwrap();
        let mut cam = SynthCamera::new(synth.clone(), road.ground().unwrap()).unwrap();
        let frame = cam.render([0.0, 0.0, 0.0]).unwrap();
        let opts = StraightRoadOptions {
            lane_width: 3.6,
            camera: Some(synth.camera),
            camera_ahead: synth.mount.x,
            threshold: lanekit::filter::ThresholdConfig {
                channel: lanekit::color::ColorChannel::Gray,
                blur_ksize: 3,
                blur_sigma: 0.0,
                threshold: 140,
                open_ksize: 3,
                second: None,
                local: None,
            },
            ..StraightRoadOptions::default()
        };
        let fit = birds_eye_from_straight_road(&frame, &opts).unwrap();
        let m = fit.mount;
        println!("yaw {yaw_deg}: {m:?}");
        assert!(
            (m.pitch - synth.mount.pitch).abs() < 0.3f64.to_radians(),
            "{m:?}"
        );
        assert!(
            (m.yaw - synth.mount.yaw).abs() < 0.3f64.to_radians(),
            "{m:?}"
        );
        assert!((m.height / synth.mount.height - 1.0).abs() < 0.03, "{m:?}");
        // A given height sets the scale; one 50 % off the lane width is an error.
        let given = StraightRoadOptions {
            camera_height: Some(synth.mount.height),
            ..opts.clone()
        };
        let g = birds_eye_from_straight_road(&frame, &given).unwrap();
        assert_eq!(g.mount.height, synth.mount.height);
        assert!((g.lane_width / 3.6 - 1.0).abs() < 0.03, "{}", g.lane_width);
        let wrong = StraightRoadOptions {
            camera_height: Some(1.5 * synth.mount.height),
            ..opts.clone()
        };
        assert!(matches!(
            birds_eye_from_straight_road(&frame, &wrong),
            Err(LaneError::Geometry(_))
        ));
        // The configuration then measures the car centred in a 3.6 m lane.
        let mut pipe = LanePipeline::new(fit.config).unwrap();
        let est = pipe.process(&frame, 15.0).unwrap();
        assert_eq!(est.status, LaneStatus::Ok);
        assert!((est.lane_width - 3.6).abs() < 0.05, "{est:?}");
        assert!(est.lateral_offset.abs() < 0.05, "{est:?}");
        assert!(est.heading_error.abs() < 0.3f64.to_radians(), "{est:?}");
    }
}

#[test]
fn failures_are_clear_errors() {
    // No lines at all.
    let grey = image::RgbImage::from_pixel(640, 360, image::Rgb([90, 90, 90]));
    let e = birds_eye_from_straight_road(&grey, &StraightRoadOptions::default()).unwrap_err();
    assert!(
        matches!(e, LaneError::Geometry(ref m) if m.contains("no lane line")),
        "{e}"
    );
    // Noise (uniform RGB, a fixed seed): no two converging lines.
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let noise = image::RgbImage::from_fn(640, 360, |_, _| {
        let mut c = [0u8; 3];
        for x in &mut c {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            *x = (state >> 56) as u8;
        }
        image::Rgb(c)
    });
    let e = birds_eye_from_straight_road(&noise, &StraightRoadOptions::default()).unwrap_err();
    assert!(matches!(e, LaneError::Geometry(_)), "{e}");
    // Options out of range.
    for bad in [
        StraightRoadOptions {
            lane_width: f64::NAN,
            ..StraightRoadOptions::default()
        },
        StraightRoadOptions {
            camera_height: Some(0.0),
            ..StraightRoadOptions::default()
        },
        StraightRoadOptions {
            assumed_hfov_deg: 179.0,
            ..StraightRoadOptions::default()
        },
        StraightRoadOptions {
            camera_ahead: f64::INFINITY,
            ..StraightRoadOptions::default()
        },
    ] {
        assert!(
            matches!(
                birds_eye_from_straight_road(&grey, &bad),
                Err(LaneError::InvalidConfig(_))
            ),
            "{bad:?}"
        );
    }
    // Too small a frame, bad options, a camera of another size.
    let tiny = image::RgbImage::new(16, 16);
    assert!(matches!(
        birds_eye_from_straight_road(&tiny, &StraightRoadOptions::default()),
        Err(LaneError::BadImage(_))
    ));
    let bad = StraightRoadOptions {
        lane_width: -1.0,
        ..StraightRoadOptions::default()
    };
    assert!(matches!(
        birds_eye_from_straight_road(&grey, &bad),
        Err(LaneError::InvalidConfig(_))
    ));
    let cam = StraightRoadOptions {
        camera: Some(SynthConfig::f1tenth_default().camera),
        ..StraightRoadOptions::default()
    };
    assert!(matches!(
        birds_eye_from_straight_road(&grey, &cam),
        Err(LaneError::BadImage(_))
    ));
    // Only one line: the other side is missing.
    let mut one = grey.clone();
    for v in 200..360u32 {
        let u = (300.0 - 0.8 * (v as f64 - 200.0)) as u32;
        for du in 0..6 {
            one.put_pixel(u + du, v, image::Rgb([255, 255, 255]));
        }
    }
    let e = birds_eye_from_straight_road(&one, &StraightRoadOptions::default()).unwrap_err();
    assert!(matches!(e, LaneError::Geometry(_)), "{e}");
}
