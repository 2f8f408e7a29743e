//! What the controller sees: ground truth, or the camera in the loop.
//!
//! Both perceptions hand the controller the car's state (world frame, at the
//! CoG) and a reference path (world frame); they differ in where the path
//! and the errors come from.
//!
//! - **Truth** ([`TruthConfig`]): the scenario's exact centre line; the state
//!   is the plant's, optionally delayed by `latency_s` and with Gaussian noise
//!   added to the lateral offset (moved along the path normal) and the yaw.
//! - **Camera** ([`CameraConfig`]): every `1/rate_hz` seconds the synthetic
//!   camera (`lanekit::synth`) renders the road from the car's pose, `lanekit`
//!   detects the lane with the speed-adaptive ROI (the current speed is its
//!   input), and the detected centre line, sampled in the vehicle frame
//!   (rear-axle origin, x forward, y left) from `reference_range_m.0` to
//!   `reference_range_m.1` metres ahead, is placed in the world with the pose
//!   at which the frame was taken (the car's odometry; ideal over the short
//!   horizon) and becomes the controller's path once `latency_s` has passed.
//!   Between frames, for dropped frames and while the lane is `Lost`, the
//!   last path is kept.

use lanekit::pipeline::PipelineConfig;
use lanekit::synth::SynthConfig;

use crate::scenario::Scale;
use crate::TestbedError;

/// Ground-truth perception.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TruthConfig {
    /// Standard deviation of Gaussian noise on the lateral offset, m (≥ 0).
    pub noise_e_y_std_m: f64,
    /// Standard deviation of Gaussian noise on the heading, rad (≥ 0).
    pub noise_e_psi_std_rad: f64,
    /// Age of the state the controller sees, s (≥ 0; rounded to plant steps).
    pub latency_s: f64,
}

/// Most points of the camera's reference path (preallocated per frame).
pub const MAX_REFERENCE_POINTS: usize = 100_000;

/// Camera-in-the-loop perception.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraConfig {
    /// Frame rate, Hz (> 0; frames are taken at control periods, so at most
    /// the control rate).
    pub rate_hz: f64,
    /// Time from exposure until the detection reaches the controller, s (≥ 0).
    pub latency_s: f64,
    /// Probability that a frame is lost before detection, in [0, 1).
    pub drop_probability: f64,
    /// Standard deviation of the renderer's sensor noise, grey levels (≥ 0).
    pub sensor_noise_std: f64,
    /// The camera and its mounting; `None` = the preset of the scenario's
    /// scale and lane ([`CameraConfig::synth_for`]).
    pub synth: Option<SynthConfig>,
    /// The lane detector; `None` = the preset matching the default camera
    /// ([`CameraConfig::pipeline_for`]).
    pub pipeline: Option<PipelineConfig>,
    /// Range of the detected centre line handed to the controller, metres
    /// ahead of the rear axle `(from, to)`; `None` = `(−0.5, 6) × lane width`.
    /// Beyond the detector's view the line is continued by its own model.
    pub reference_range_m: Option<(f64, f64)>,
    /// Number of reference points sampled over the range (≥ 4).
    pub reference_points: usize,
}

impl Default for CameraConfig {
    /// 30 Hz, no latency, no drops, sensor noise 2 grey levels, presets by scale,
    /// 48 reference points.
    fn default() -> Self {
        Self {
            rate_hz: 30.0,
            latency_s: 0.0,
            drop_probability: 0.0,
            sensor_noise_std: 2.0,
            synth: None,
            pipeline: None,
            reference_range_m: None,
            reference_points: 48,
        }
    }
}

/// Which preset camera a road gets.
fn preset(scale: Scale, lane_width: f64) -> u8 {
    match scale {
        Scale::Tenth => 0,
        // The monosim track's 1 m lane: the original authors' camera.
        Scale::Full if lane_width < 1.5 => 1,
        Scale::Full => 2,
    }
}

impl CameraConfig {
    /// The camera (or `synth` when set) with this config's sensor noise. The
    /// presets: 1:10 → `SynthConfig::f1tenth_default`; full size on a lane
    /// narrower than 1.5 m (the monosim track) → `SynthConfig::monosim`, the
    /// original authors' camera; other full-size roads → `SynthConfig::full_size_default`.
    pub fn synth_for(&self, scale: Scale, lane_width: f64) -> SynthConfig {
        let mut s = self
            .synth
            .clone()
            .unwrap_or_else(|| match preset(scale, lane_width) {
                0 => SynthConfig::f1tenth_default(),
                1 => SynthConfig::monosim(),
                _ => SynthConfig::full_size_default(),
            });
        s.sensor_noise_std = self.sensor_noise_std;
        s
    }

    /// The lane detector (or `pipeline` when set) matching
    /// [`CameraConfig::synth_for`]'s preset: `PipelineConfig::synthetic_f1tenth`,
    /// `PipelineConfig::monosim` or `PipelineConfig::synthetic_full_size`.
    pub fn pipeline_for(&self, scale: Scale, lane_width: f64) -> PipelineConfig {
        self.pipeline
            .clone()
            .unwrap_or_else(|| match preset(scale, lane_width) {
                0 => PipelineConfig::synthetic_f1tenth(),
                1 => PipelineConfig::monosim(),
                _ => PipelineConfig::synthetic_full_size(),
            })
    }
}

/// Which perception the closed loop uses.
#[derive(Debug, Clone, PartialEq)]
// A config value built once per run: the size difference does not matter.
#[allow(clippy::large_enum_variant)]
pub enum PerceptionConfig {
    /// Ground truth (optionally noisy and late).
    Truth(TruthConfig),
    /// The synthetic camera and `lanekit`.
    Camera(CameraConfig),
}

impl Default for PerceptionConfig {
    /// The camera in the loop, as the seed experiment.
    fn default() -> Self {
        Self::camera()
    }
}

impl PerceptionConfig {
    /// Exact ground truth.
    pub fn truth() -> Self {
        Self::Truth(TruthConfig::default())
    }

    /// The camera with [`CameraConfig::default`].
    pub fn camera() -> Self {
        Self::Camera(CameraConfig::default())
    }

    /// `"truth"` or `"camera"`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Truth(_) => "truth",
            Self::Camera(_) => "camera",
        }
    }

    /// Parses `truth` or `camera` into the default config of that kind.
    pub fn parse(s: &str) -> Result<Self, TestbedError> {
        match s.trim().to_ascii_lowercase().as_str() {
            "truth" => Ok(Self::truth()),
            "camera" => Ok(Self::camera()),
            _ => Err(TestbedError::Unknown {
                what: "perception",
                name: s.to_string(),
                known: "truth, camera".into(),
            }),
        }
    }

    /// Checks the ranges documented on the fields.
    pub fn validate(&self) -> Result<(), TestbedError> {
        let nonneg = |name: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(TestbedError::config(format!(
                    "{name} must be finite and ≥ 0, got {v}"
                )))
            }
        };
        match self {
            Self::Truth(t) => {
                nonneg("truth noise_e_y_std_m", t.noise_e_y_std_m)?;
                nonneg("truth noise_e_psi_std_rad", t.noise_e_psi_std_rad)?;
                nonneg("truth latency_s", t.latency_s)?;
            }
            Self::Camera(c) => {
                if !(c.rate_hz.is_finite() && c.rate_hz > 0.0) {
                    return Err(TestbedError::config(format!(
                        "camera rate_hz must be finite and > 0, got {}",
                        c.rate_hz
                    )));
                }
                nonneg("camera latency_s", c.latency_s)?;
                nonneg("camera sensor_noise_std", c.sensor_noise_std)?;
                if !(0.0..1.0).contains(&c.drop_probability) {
                    return Err(TestbedError::config(format!(
                        "camera drop_probability must be in [0, 1), got {}",
                        c.drop_probability
                    )));
                }
                if !(4..=MAX_REFERENCE_POINTS).contains(&c.reference_points) {
                    return Err(TestbedError::config(format!(
                        "camera reference_points must be in [4, {MAX_REFERENCE_POINTS}] \
                         (they are preallocated per frame), got {}",
                        c.reference_points
                    )));
                }
                if let Some((a, b)) = c.reference_range_m {
                    if !(a.is_finite() && b.is_finite() && b > a) {
                        return Err(TestbedError::config(format!(
                            "camera reference_range_m must be finite with from < to, got ({a}, {b})"
                        )));
                    }
                }
                if let Some(s) = &c.synth {
                    s.validate()?;
                }
                if let Some(p) = &c.pipeline {
                    p.validate()?;
                }
            }
        }
        Ok(())
    }
}
