//! Another camera in the loop (issue 13, item 3): a `camera` and `mount` that
//! replace the preset's are rendered AND used by the preset pipeline's metric
//! bird's-eye view, so the car still keeps its lane; the preset pipeline given
//! explicitly (the old geometry) misreads the same frames. Truth: the
//! simulator's own lateral error of the CoG (`Series::e_y`), independent of
//! the pipeline.
#![allow(clippy::unwrap_used)]

use lanekit::camera::CameraModel;
use lanekit::geometry::CameraMount;
use lanekit::pipeline::PipelineConfig;
use lanekit::warp::BirdsEye;
use testbed::controllers::ControllerKind;
use testbed::perception::{CameraConfig, PerceptionConfig};
use testbed::record::Run;
use testbed::scenario::{Scale, Scenario};
use testbed::sim::{run, SimConfig};

/// A wider lens with an off-centre principal point, mounted lower, further
/// back and steeper than the 1:10 preset (fx 380, 0.15 m high, 20°).
fn other_camera() -> (CameraModel, CameraMount) {
    let cam = CameraModel::pinhole(640, 480, 300.0, 305.0, 330.0, 250.0).unwrap();
    let mount = CameraMount {
        x: 0.05,
        y: 0.02,
        height: 0.20,
        pitch: 27f64.to_radians(),
        ..CameraMount::default()
    };
    (cam, mount)
}

fn camera_cfg(pipeline: Option<PipelineConfig>, duration_s: f64) -> SimConfig {
    let (cam, mount) = other_camera();
    SimConfig {
        duration_s: Some(duration_s),
        perception: PerceptionConfig::Camera(CameraConfig {
            camera: Some(cam),
            mount: Some(mount),
            pipeline,
            ..CameraConfig::default()
        }),
        ..SimConfig::default()
    }
}

/// Median |perceived − true| lateral error of the CoG over the run, m.
fn median_perception_error(r: &Run) -> f64 {
    let s = &r.series;
    let mut d: Vec<f64> = s
        .e_y_perceived
        .iter()
        .zip(&s.e_y)
        .filter(|(p, _)| p.is_finite())
        .map(|(p, t)| (p - t).abs())
        .collect();
    assert!(d.len() > 20, "{} perceived samples", d.len());
    d.sort_by(f64::total_cmp);
    d[d.len() / 2]
}

#[test]
fn the_preset_pipeline_takes_the_replaced_camera_and_mount() {
    let (cam, mount) = other_camera();
    let p = camera_cfg(None, 1.0);
    let PerceptionConfig::Camera(c) = &p.perception else {
        unreachable!()
    };
    let pipe = c.pipeline_for(Scale::Tenth, 0.8);
    let BirdsEye::Mount {
        camera: pc,
        mount: pm,
        grid,
    } = &pipe.geometry.birds_eye
    else {
        panic!("the 1:10 preset has a metric view")
    };
    assert_eq!((*pc, *pm), (cam, mount));
    let preset = PipelineConfig::synthetic_f1tenth();
    let BirdsEye::Mount { grid: g0, .. } = &preset.geometry.birds_eye else {
        unreachable!()
    };
    assert_eq!(grid, g0, "the ground grid stays the preset's");
    // Nothing replaced: exactly the preset.
    assert_eq!(
        CameraConfig::default().pipeline_for(Scale::Tenth, 0.8),
        preset
    );
}

#[test]
fn another_camera_keeps_the_lane_with_its_own_geometry() {
    for (name, seconds) in [("straight", 5.0), ("curve", 6.0)] {
        let sc = Scenario::builtin(name, Scale::Tenth).unwrap();
        let good = run(&sc, ControllerKind::Mpc, &camera_cfg(None, seconds)).unwrap();
        let err_good = median_perception_error(&good);
        let max_e = good.series.e_y.iter().fold(0.0f64, |m, e| m.max(e.abs()));
        assert!(
            good.completed && max_e < good.departure_threshold_m,
            "{name}: completed {} max |e_y| {max_e:.3} {:?}",
            good.completed,
            good.abort_reason
        );
        assert!(
            err_good < 0.02,
            "{name}: median perception error {err_good:.4} m"
        );
        if name != "curve" {
            continue;
        }
        // The same frames through the preset's own geometry: misread.
        let wrong = run(
            &sc,
            ControllerKind::Mpc,
            &camera_cfg(Some(PipelineConfig::synthetic_f1tenth()), 3.0),
        )
        .unwrap();
        let seen = wrong
            .series
            .e_y_perceived
            .iter()
            .filter(|p| p.is_finite())
            .count();
        let failed = !wrong.completed
            || seen <= 20
            || median_perception_error(&wrong) > 2.0 * err_good.max(0.01);
        println!(
            "{name}: good {err_good:.4} m; preset geometry completed {} seen {seen} {}",
            wrong.completed,
            if seen > 20 {
                median_perception_error(&wrong)
            } else {
                f64::NAN
            }
        );
        assert!(
            failed,
            "{name}: the preset geometry read this camera as well"
        );
    }
}
