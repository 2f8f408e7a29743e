//! The fused per-frame path of `LanePipeline::process` against the
//! stage-by-stage reference `LanePipeline::process_staged` (the public
//! stage functions one after the other), and the row-run arc fit
//! (`ArcFitMethod::Rows`, the default) against the per-point fit
//! (`ArcFitMethod::Pointwise`), on every committed photo (both Udacity sets
//! with their presets, the advanced set also undistorted and at 640x480) and
//! on synthetic frames of the three synthetic presets (clean and with sensor
//! noise, straight and curved, tracked over short sequences).
//!
//! - fused vs staged: the bird's-eye image, the binary mask, the intensity
//!   image and the whole estimate are identical, frame after frame;
//! - rows vs pointwise: same status on every frame, and the estimates agree
//!   (offset and width within 0.5 % of the lane width, heading within 0.1°,
//!   curvature within 2e-3 + 5 % of its value); every photo stays `Ok`.
#![allow(clippy::unwrap_used)]

mod common;

use std::path::Path;

use image::RgbImage;
use lanekit::arc::ArcFitMethod;
use lanekit::pipeline::{LanePipeline, PipelineConfig};
use lanekit::search::{LaneEstimate, LaneStatus};
use lanekit::synth::{curved_road, straight_road, RoadStyle, SynthCamera, SynthConfig};
use lanekit::warp::{read_image, resize};

fn photos(set: &str) -> Vec<RgbImage> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../data/udacity")
        .join(set)
        .join("test_images");
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "jpg"))
        .collect();
    files.sort();
    files
        .iter()
        .map(|f| read_image(f, lanekit::ChannelOrder::Bgr).unwrap())
        .collect()
}

/// Every photo case: (name, configuration, frames, speed, photos must be `Ok`).
fn photo_cases() -> Vec<(&'static str, PipelineConfig, Vec<RgbImage>, f64, bool)> {
    let adv = photos("CarND-Advanced-Lane-Lines");
    let mut und = PipelineConfig::udacity_advanced();
    und.geometry.undistort = Some(common::udacity_camera().scaled(640, 360).unwrap());
    let mut small = PipelineConfig::udacity_advanced();
    (small.input_width, small.input_height) = (640, 480);
    let adv_small = adv.iter().map(|f| resize(f, 640, 480).unwrap()).collect();
    vec![
        (
            "advanced",
            PipelineConfig::udacity_advanced(),
            adv.clone(),
            25.0,
            true,
        ),
        ("advanced undistorted", und, adv, 25.0, false),
        ("advanced 640x480", small, adv_small, 25.0, false),
        (
            "p1",
            PipelineConfig::udacity_p1(),
            photos("CarND-LaneLines-P1"),
            25.0,
            true,
        ),
    ]
}

/// Synthetic sequences: (name, configuration, frames, speed).
fn synthetic_cases() -> Vec<(String, PipelineConfig, Vec<RgbImage>, f64)> {
    let mut out = Vec::new();
    let presets = [
        (
            "f1tenth",
            SynthConfig::f1tenth_default(),
            PipelineConfig::synthetic_f1tenth(),
            RoadStyle::f1tenth(),
            [4.0, -10.0],
        ),
        (
            "full size",
            SynthConfig::full_size_default(),
            PipelineConfig::synthetic_full_size(),
            RoadStyle {
                lane_width: 3.6,
                marking_width: 0.15,
                ..RoadStyle::f1tenth()
            },
            [60.0, -150.0],
        ),
        (
            "monosim",
            SynthConfig::monosim(),
            PipelineConfig::monosim(),
            RoadStyle::monosim(),
            [20.0, -20.0],
        ),
    ];
    for (name, synth, pipe, style, radii) in presets {
        let lw = style.lane_width;
        for (ri, radius) in [None, Some(radii[0]), Some(radii[1])]
            .into_iter()
            .enumerate()
        {
            let road = match radius {
                None => straight_road(-5.0 * lw, 20.0 * lw, &style).unwrap(),
                Some(r) => {
                    curved_road(r, -2.0 * lw, (15.0 * lw).min(2.5 * r.abs()), &style).unwrap()
                }
            };
            for noisy in [false, true] {
                let mut cfg = synth.clone();
                if noisy {
                    cfg.sensor_noise_std = 8.0;
                    cfg.seed = 11 + ri as u64;
                }
                let mut cam = SynthCamera::new(cfg, road.ground().unwrap()).unwrap();
                // Drive a little along the road, starting off centre and yawed.
                let frames = (0..3)
                    .map(|i| {
                        let s = 0.05 * lw * i as f64;
                        cam.render([s, 0.12 * lw - 0.05 * lw * i as f64, 0.04 - 0.02 * i as f64])
                            .unwrap()
                    })
                    .collect();
                out.push((
                    format!("{name} R={radius:?} noisy={noisy}"),
                    pipe.clone(),
                    frames,
                    1.0,
                ));
            }
        }
    }
    out
}

#[test]
fn fused_path_equals_the_staged_reference() {
    let mut cases: Vec<(String, PipelineConfig, Vec<RgbImage>, f64)> = photo_cases()
        .into_iter()
        .map(|(n, c, f, s, _)| (n.to_string(), c, f, s))
        .collect();
    // The local-contrast test beside a second channel (the photo presets
    // have none of their own).
    let with_local: Vec<_> = cases
        .iter()
        .map(|(n, c, f, s)| {
            let mut c = c.clone();
            c.threshold.local = Some(lanekit::contrast::LocalContrast::default());
            (format!("{n} +local"), c, f.clone(), *s)
        })
        .collect();
    cases.extend(with_local);
    cases.extend(synthetic_cases());
    let mut frames_checked = 0;
    for (name, cfg, frames, speed) in cases {
        let mut fused = LanePipeline::new(cfg.clone()).unwrap();
        let mut staged = LanePipeline::new(cfg).unwrap();
        for (i, f) in frames.iter().enumerate() {
            let a = fused.process(f, speed).unwrap().clone();
            let b = staged.process_staged(f, speed).unwrap().clone();
            let ctx = format!("{name} frame {i}");
            assert!(
                fused.birds_eye() == staged.birds_eye(),
                "{ctx}: bird's-eye image"
            );
            assert!(fused.binary() == staged.binary(), "{ctx}: binary mask");
            assert!(fused.intensity() == staged.intensity(), "{ctx}: intensity");
            assert_eq!(a, b, "{ctx}: estimate");
            frames_checked += 1;
        }
    }
    assert!(frames_checked >= 80, "{frames_checked}");
}

/// The estimate of the same frames with the per-point arc fit.
fn pointwise(cfg: &PipelineConfig) -> PipelineConfig {
    let mut c = cfg.clone();
    c.tracker.arc_fit.method = ArcFitMethod::Pointwise;
    c
}

/// Worst differences (fraction of the lane width, degrees) between two estimates of one frame.
fn compare(a: &LaneEstimate, b: &LaneEstimate, lane_width: f64, ctx: &str) -> (f64, f64) {
    assert_eq!(a.status, b.status, "{ctx}: status {a:?} vs {b:?}");
    if a.status == LaneStatus::Lost {
        return (0.0, 0.0);
    }
    let off = (a.lateral_offset - b.lateral_offset).abs() / lane_width;
    let wid = (a.lane_width - b.lane_width).abs() / lane_width;
    let head = (a.heading_error - b.heading_error).abs().to_degrees();
    let curv = (a.curvature - b.curvature).abs();
    assert!(
        off <= 0.005 && wid <= 0.005,
        "{ctx}: offset/width {off} {wid}: {a:?} vs {b:?}"
    );
    assert!(head <= 0.1, "{ctx}: heading {head} deg: {a:?} vs {b:?}");
    assert!(
        curv <= 2e-3 + 0.05 * b.curvature.abs(),
        "{ctx}: curvature {curv}: {a:?} vs {b:?}"
    );
    (off.max(wid), head)
}

#[test]
fn row_run_arc_fit_agrees_with_the_pointwise_fit() {
    let mut worst = (0.0f64, 0.0f64);
    for (name, cfg, frames, speed, must_be_ok) in photo_cases() {
        let mut rows = LanePipeline::new(cfg.clone()).unwrap();
        let mut points = LanePipeline::new(pointwise(&cfg)).unwrap();
        for (i, f) in frames.iter().enumerate() {
            rows.reset();
            points.reset();
            let a = rows.process(f, speed).unwrap().clone();
            let b = points.process(f, speed).unwrap().clone();
            let ctx = format!("{name} photo {i}");
            if must_be_ok {
                assert_eq!(a.status, LaneStatus::Ok, "{ctx}");
            }
            let d = compare(&a, &b, 3.7, &ctx);
            worst = (worst.0.max(d.0), worst.1.max(d.1));
        }
    }
    for (name, cfg, frames, speed) in synthetic_cases() {
        let lw = cfg.tracker.lane_width_nominal;
        let mut rows = LanePipeline::new(cfg.clone()).unwrap();
        let mut points = LanePipeline::new(pointwise(&cfg)).unwrap();
        for (i, f) in frames.iter().enumerate() {
            let a = rows.process(f, speed).unwrap().clone();
            let b = points.process(f, speed).unwrap().clone();
            let d = compare(&a, &b, lw, &format!("{name} frame {i}"));
            worst = (worst.0.max(d.0), worst.1.max(d.1));
        }
    }
    println!(
        "rows vs pointwise: worst offset/width difference {:.4} lane widths, heading {:.3} deg",
        worst.0, worst.1
    );
}
