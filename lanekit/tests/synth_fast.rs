//! The opt-in fast renderer ([`SynthCamera::render_fast`], precomputed
//! ground rays) against the exact per-pixel one ([`SynthCamera::render`]):
//! away from marking edges the two frames agree, and the lane pipeline reads
//! the same lane from both. Flat asphalt and no sensor noise, so the only
//! differences are the fast path's edge sampling.
#![allow(clippy::unwrap_used)]

use lanekit::pipeline::{LanePipeline, PipelineConfig};
use lanekit::synth::{curved_road, straight_road, Road, RoadStyle, SynthCamera, SynthConfig};
use lanekit::ChannelOrder;

fn style() -> RoadStyle {
    RoadStyle {
        noise_amplitude: 0,
        ..RoadStyle::f1tenth()
    }
}

fn camera(road: &Road) -> SynthCamera {
    let cfg = SynthConfig {
        order: ChannelOrder::Bgr,
        ..SynthConfig::f1tenth_default()
    };
    SynthCamera::new(cfg, road.ground().unwrap()).unwrap()
}

/// Roads and poses on them (x, y, yaw: m, m, rad), off centre and askew.
fn cases() -> Vec<(Road, [f64; 3])> {
    let s = style();
    vec![
        (straight_road(-5.0, 50.0, &s).unwrap(), [0.0, 0.1, 0.03]),
        (straight_road(-5.0, 50.0, &s).unwrap(), [1.0, -0.12, -0.05]),
        // A left bend of radius 3 m through the origin, heading +x.
        (curved_road(3.0, -2.0, 15.0, &s).unwrap(), [0.0, 0.05, 0.0]),
        (
            curved_road(-4.0, -2.0, 15.0, &s).unwrap(),
            [0.0, -0.08, 0.04],
        ),
    ]
}

/// The exact and the fast frame of each case.
fn frames() -> Vec<(image::RgbImage, image::RgbImage)> {
    cases()
        .into_iter()
        .map(|(road, pose)| {
            let mut cam = camera(&road);
            (cam.render(pose).unwrap(), cam.render_fast(pose).unwrap())
        })
        .collect()
}

#[test]
fn fast_frames_match_exact_frames_away_from_edges() {
    for (i, (exact, fast)) in frames().into_iter().enumerate() {
        assert_eq!(exact.dimensions(), fast.dimensions());
        let n = exact.as_raw().len();
        let far = exact
            .as_raw()
            .iter()
            .zip(fast.as_raw())
            .filter(|(a, b)| a.abs_diff(**b) > 8)
            .count();
        println!("case {i}: {far} of {n} channel values differ by > 8");
        // Marking edges are a small share of the frame.
        assert!(
            (far as f64) < 0.01 * n as f64,
            "case {i}: {far} of {n} channel values differ by more than 8 grey levels"
        );
    }
}

#[test]
fn the_pipeline_reads_the_same_lane_from_fast_frames() {
    for (i, (exact, fast)) in frames().into_iter().enumerate() {
        let mut p1 = LanePipeline::new(PipelineConfig::synthetic_f1tenth()).unwrap();
        let mut p2 = LanePipeline::new(PipelineConfig::synthetic_f1tenth()).unwrap();
        let a = p1.process(&exact, 1.5).unwrap().clone();
        let b = p2.process(&fast, 1.5).unwrap().clone();
        println!(
            "case {i}: {:?} offset {:.5} / {:.5} m, heading {:.5} / {:.5} rad",
            a.status, a.lateral_offset, b.lateral_offset, a.heading_error, b.heading_error
        );
        assert_eq!(a.status, b.status, "case {i}");
        assert!(
            (a.lateral_offset - b.lateral_offset).abs() < 0.005,
            "case {i}: offset {} vs {}",
            a.lateral_offset,
            b.lateral_offset
        );
        assert!(
            (a.heading_error - b.heading_error).abs() < 0.3f64.to_radians(),
            "case {i}: heading {} vs {}",
            a.heading_error,
            b.heading_error
        );
        assert!((a.curvature - b.curvature).abs() < 0.05, "case {i}");
    }
}
