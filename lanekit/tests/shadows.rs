//! Markings in shadow (issue 13): the synthetic presets' local-contrast test
//! (`lanekit::contrast`) finds lines that a shadow darkens below the global
//! threshold and adds nothing in full light. Truth: the road's own
//! `lane_truth` and the same pipeline without the test. (That noise frames
//! still never count as lanes is `tracker_pipeline.rs`'s noise tests.)
#![allow(clippy::unwrap_used)]

use image::RgbImage;
use lanekit::pipeline::{LanePipeline, PipelineConfig};
use lanekit::search::LaneStatus;
use lanekit::synth::{
    curved_road, straight_road, Ground, LineStyle, MarkingColor, Road, RoadStyle, Shadow,
    SynthCamera, SynthConfig,
};

/// A 1:10 road with the given left and right paint, 0.05 m wide.
fn style(left: MarkingColor, right: MarkingColor) -> RoadStyle {
    let line = |color| LineStyle {
        color,
        dashed: None,
        width: Some(0.05),
    };
    RoadStyle {
        left: Some(line(left)),
        right: Some(line(right)),
        ..RoadStyle::f1tenth()
    }
}

/// The frame from `pose` with the whole ground under a shadow of `factor`
/// (1 = none), sensor noise 2 grey levels.
fn render(road: &Road, factor: f64, pose: [f64; 3]) -> RgbImage {
    let mut ground = road.ground().unwrap();
    if let Ground::Procedural { shadows, .. } = &mut ground {
        if factor < 1.0 {
            shadows.push(Shadow {
                polygon: vec![[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [-50.0, 50.0]],
                factor,
            });
        }
    }
    let synth = SynthConfig {
        sensor_noise_std: 2.0,
        seed: 5,
        ..SynthConfig::f1tenth_default()
    };
    SynthCamera::new(synth, ground)
        .unwrap()
        .render(pose)
        .unwrap()
}

fn pipeline(local: bool) -> LanePipeline {
    let mut cfg = PipelineConfig::synthetic_f1tenth();
    assert!(cfg.threshold.local.is_some(), "the preset has the test");
    if !local {
        cfg.threshold.local = None;
    }
    LanePipeline::new(cfg).unwrap()
}

#[test]
fn white_and_yellow_lines_in_dark_shadow_are_both_found() {
    let pose = [0.0, 0.05, 0.02];
    for (l, r) in [
        (MarkingColor::White, MarkingColor::Yellow),
        (MarkingColor::Yellow, MarkingColor::White),
    ] {
        let road = straight_road(-4.0, 20.0, &style(l, r)).unwrap();
        let truth = road.lane_truth(pose).unwrap();
        for factor in [0.8, 0.6, 0.5, 0.4, 0.32] {
            let img = render(&road, factor, pose);
            let ctx = format!("{l:?}/{r:?} under {factor}");
            let est = pipeline(true).process(&img, 0.0).unwrap().clone();
            assert_eq!(est.status, LaneStatus::Ok, "{ctx}: {est:?}");
            assert!(
                (est.lateral_offset - truth.lateral_offset).abs() < 0.01,
                "{ctx}: offset {} truth {}",
                est.lateral_offset,
                truth.lateral_offset
            );
            assert!(
                (est.heading_error - truth.heading_error).abs() < 0.5f64.to_radians(),
                "{ctx}: heading {} truth {}",
                est.heading_error,
                truth.heading_error
            );
            assert!(
                (est.lane_width - 0.8).abs() < 0.03,
                "{ctx}: {}",
                est.lane_width
            );
            // Without the test the global threshold loses both lines from a
            // factor of 0.6 (white paint, 235, falls to 141 and its blurred
            // core below 140).
            if factor <= 0.6 {
                let est = pipeline(false).process(&img, 0.0).unwrap().clone();
                assert_eq!(est.status, LaneStatus::Lost, "{ctx} without the test");
            }
        }
    }
}

#[test]
fn in_full_light_the_test_marks_nothing_the_threshold_does_not() {
    let st = RoadStyle::f1tenth();
    let roads = [
        straight_road(-4.0, 20.0, &st).unwrap(),
        curved_road(4.0, -1.6, 10.0, &st).unwrap(),
        curved_road(-4.0, -1.6, 10.0, &st).unwrap(),
        curved_road(2.0, -1.6, 5.0, &st).unwrap(),
    ];
    for (i, road) in roads.iter().enumerate() {
        for pose in [[0.0, 0.0, 0.0], [0.0, -0.16, -0.05], [0.0, 0.16, 0.05]] {
            let img = render(road, 1.0, pose);
            let (mut on, mut off) = (pipeline(true), pipeline(false));
            on.process(&img, 0.0).unwrap();
            off.process(&img, 0.0).unwrap();
            let marked = off.binary().as_raw().iter().filter(|&&p| p != 0).count();
            assert!(marked > 300, "road {i} {pose:?}: {marked} marked");
            assert!(on.binary() == off.binary(), "road {i} {pose:?}");
        }
    }
}
