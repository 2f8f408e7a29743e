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

use image::RgbImage;
use lanekit::camera::CameraModel;
use lanekit::geometry::CameraMount;
use lanekit::pipeline::{LanePipeline, PipelineConfig};
use lanekit::search::{LaneEstimate, LaneStatus};
use lanekit::synth::{SynthCamera, SynthConfig};
use lanekit::tracker::Odometry;
use lanekit::warp::BirdsEye;
use rand::Rng;
use rand_distr::{Distribution, Normal};

use crate::faults::FrameFault;
use crate::scenario::{Scale, Scenario};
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

/// Which of the synthetic camera's two renderers draws the frames
/// (`lanekit::synth`, module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Renderer {
    /// `SynthCamera::render_into`: the exact analytic world at every pixel
    /// (anti-aliased marking coverage). The default: every camera-in-the-loop
    /// figure and test of this crate was made with it.
    #[default]
    Reference,
    /// `SynthCamera::render_fast_into`: paint and shadows rasterised once in
    /// world coordinates, each pixel one transform and a few lookups; about
    /// ten times faster, the same markings to within the raster's resolution
    /// (its asphalt texture and sensor noise are other draws of the same
    /// statistics, so its frames differ byte for byte).
    Fast,
}

named_enum!(Renderer, "renderer", Reference => "reference", Fast => "fast");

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
    /// Replaces the camera (intrinsics, distortion) of `synth` or the preset.
    pub camera: Option<CameraModel>,
    /// Replaces the mounting (relative to the REAR AXLE) of `synth` or the preset.
    pub mount: Option<CameraMount>,
    /// The lane detector; `None` = the preset matching the default camera
    /// ([`CameraConfig::pipeline_for`]).
    pub pipeline: Option<PipelineConfig>,
    /// Range of the detected centre line handed to the controller, metres
    /// ahead of the rear axle `(from, to)`; `None` = `(−0.5, 6) × lane width`.
    /// Beyond the detector's view the line is continued by its own model.
    pub reference_range_m: Option<(f64, f64)>,
    /// Number of reference points sampled over the range (≥ 4).
    pub reference_points: usize,
    /// Noise of the odometry handed to the tracker: standard deviation of
    /// the speed as a fraction of it, and of the yaw rate (rad/s), per
    /// frame interval (both ≥ 0).
    pub odometry_noise: (f64, f64),
    /// The renderer of the frames ([`Renderer::Reference`] by default).
    pub renderer: Renderer,
}

impl Default for CameraConfig {
    /// 30 Hz, no latency, no drops, sensor noise 2 grey levels, presets by scale,
    /// 48 reference points, odometry noise 1 % of the speed and 0.01 rad/s,
    /// the reference renderer.
    fn default() -> Self {
        Self {
            rate_hz: 30.0,
            latency_s: 0.0,
            drop_probability: 0.0,
            sensor_noise_std: 2.0,
            synth: None,
            camera: None,
            mount: None,
            pipeline: None,
            reference_range_m: None,
            reference_points: 48,
            odometry_noise: (0.01, 0.01),
            renderer: Renderer::Reference,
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
    /// The camera (or `synth` when set, with `camera` and `mount` replacing
    /// its own when set) with this config's sensor noise. The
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
        if let Some(c) = self.camera {
            s.camera = c;
        }
        if let Some(m) = self.mount {
            s.mount = m;
        }
        s
    }

    /// The lane detector (or `pipeline` when set) matching
    /// [`CameraConfig::synth_for`]'s preset: `PipelineConfig::synthetic_f1tenth`,
    /// `PipelineConfig::monosim` or `PipelineConfig::synthetic_full_size`.
    ///
    /// Without `pipeline`, a `camera` or `mount` that replaces the preset's
    /// replaces it in the preset pipeline's metric bird's-eye geometry too
    /// (the car knows its own calibrated camera): the pipeline's input size
    /// becomes the camera's, and its ground grid and window sizes stay the
    /// preset's. A given `pipeline` is used as it is.
    pub fn pipeline_for(&self, scale: Scale, lane_width: f64) -> PipelineConfig {
        if let Some(p) = &self.pipeline {
            return p.clone();
        }
        let mut p = match preset(scale, lane_width) {
            0 => PipelineConfig::synthetic_f1tenth(),
            1 => PipelineConfig::monosim(),
            _ => PipelineConfig::synthetic_full_size(),
        };
        if self.camera.is_none() && self.mount.is_none() {
            return p;
        }
        let synth = self.synth_for(scale, lane_width);
        if let BirdsEye::Mount { camera, mount, .. } = &mut p.geometry.birds_eye {
            let (w, h) = (
                synth.camera.intrinsics.width,
                synth.camera.intrinsics.height,
            );
            *mount = synth.mount;
            // With a resize the geometry sees the resized frame; an invalid
            // camera stays unscaled, so the pipeline's own size check names it.
            *camera = match p.geometry.resize {
                Some((rw, rh)) => synth.camera.scaled(rw, rh).unwrap_or(synth.camera),
                None => synth.camera,
            };
            p.input_width = w;
            p.input_height = h;
        }
        p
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

    /// Name of the camera's renderer (`"reference"` or `"fast"`), `None`
    /// under truth perception.
    pub fn renderer_name(&self) -> Option<&'static str> {
        match self {
            Self::Truth(_) => None,
            Self::Camera(c) => Some(c.renderer.name()),
        }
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
                nonneg("camera odometry_noise speed fraction", c.odometry_noise.0)?;
                nonneg("camera odometry_noise yaw rate", c.odometry_noise.1)?;
                if let Some(s) = &c.synth {
                    s.validate()?;
                }
                if let Some(cam) = &c.camera {
                    cam.validate()?;
                }
                if let Some(m) = &c.mount {
                    m.validate()?;
                }
                if let Some(p) = &c.pipeline {
                    p.validate()?;
                }
            }
        }
        Ok(())
    }
}

/// The odometry (rear axle) that takes pose `p0` to `p1` (world `[x, y,
/// yaw]`) in `dt` s along a constant-speed, constant-yaw-rate arc: the
/// exact inverse of [`Odometry::displacement`].
pub fn odometry_between(p0: [f64; 3], p1: [f64; 3], dt: f64) -> Odometry {
    let (sn, cs) = p0[2].sin_cos();
    let (dx, dy) = (p1[0] - p0[0], p1[1] - p0[1]);
    let d = [cs * dx + sn * dy, -sn * dx + cs * dy];
    let a = (p1[2] - p0[2] + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
        - std::f64::consts::PI;
    let sinc = |z: f64| {
        if z.abs() < 1e-4 {
            1.0 - z * z / 6.0
        } else {
            z.sin() / z
        }
    };
    let ca = dt * sinc(a);
    let cb = dt * 0.5 * a * sinc(0.5 * a).powi(2);
    let det = ca * ca + cb * cb;
    if !(dt > 0.0 && det > 0.0) {
        return Odometry::new(0.0, 0.0, dt.max(0.0));
    }
    Odometry {
        speed_mps: (ca * d[0] + cb * d[1]) / det,
        yaw_rate_rps: a / dt,
        dt_s: dt,
        lateral_speed_mps: (-cb * d[0] + ca * d[1]) / det,
    }
}

/// One processed camera frame.
#[derive(Debug, Clone)]
pub(crate) struct Detection {
    /// The estimate (vehicle frame at the rear axle of `pose`).
    pub estimate: LaneEstimate,
    /// The rear-axle pose the frame was taken from (world).
    pub pose: [f64; 3],
    /// Wall-clock time of the detection, µs.
    pub time_us: f64,
    /// Simulated time the processed image was exposed, s (earlier than the
    /// detection's time for a frozen camera's repeated frame).
    pub exposure: f64,
}

/// State of the camera perception between control periods: the synthetic
/// camera, the pipeline, and the odometry since the last processed frame.
pub(crate) struct CameraState {
    cam: SynthCamera,
    pipe: LanePipeline,
    frame: RgbImage,
    pub period: f64,
    pub next_frame_t: f64,
    pub latency: f64,
    pub drop_p: f64,
    pub range: (f64, f64),
    pub samples: Vec<[f64; 4]>,
    last: Option<(f64, [f64; 3])>,
    odo_noise: (f64, f64),
    renderer: Renderer,
    /// Exposure time of the frame a frozen camera keeps delivering.
    frozen_exposure: Option<f64>,
}

impl CameraState {
    /// The camera and pipeline of `c` for `scenario` (renderer seeded with `seed`).
    pub fn new(c: &CameraConfig, scenario: &Scenario, seed: u64) -> Result<Self, TestbedError> {
        let lw = scenario.road.lane_width;
        let mut synth = c.synth_for(scenario.scale, lw);
        synth.seed = seed;
        let ground = scenario.road()?.ground()?;
        let cam = SynthCamera::new(synth, ground)?;
        let pipe = LanePipeline::new(c.pipeline_for(scenario.scale, lw))?;
        let frame = RgbImage::new(cam.width(), cam.height());
        let range = c.reference_range_m.unwrap_or((-0.5 * lw, 6.0 * lw));
        Ok(Self {
            cam,
            pipe,
            frame,
            period: 1.0 / c.rate_hz,
            next_frame_t: 0.0,
            latency: c.latency_s,
            drop_p: c.drop_probability,
            range,
            samples: vec![[0.0; 4]; c.reference_points],
            last: None,
            odo_noise: c.odometry_noise,
            renderer: c.renderer,
            frozen_exposure: None,
        })
    }

    /// Renders the frame seen from the rear-axle pose `p_ra` at time `t` and
    /// detects the lane with the odometry since the last processed frame
    /// (noisy as configured; the first frame gets the speed `v` only).
    pub fn detect(
        &mut self,
        t: f64,
        p_ra: [f64; 3],
        v: f64,
        rng: &mut impl Rng,
        fault: FrameFault,
    ) -> Result<Detection, TestbedError> {
        let exposure = self.expose(t, p_ra, fault)?;
        let odo = self.last.map(|(t0, p0)| {
            let mut o = odometry_between(p0, p_ra, (t - t0).max(1e-6));
            let (sv, sr) = self.odo_noise;
            if let Ok(n) = Normal::new(0.0, 1.0) {
                o.speed_mps *= 1.0 + sv * n.sample(rng);
                o.yaw_rate_rps += sr * n.sample(rng);
            }
            o
        });
        self.last = Some((t, p_ra));
        let t0 = std::time::Instant::now();
        let est = match odo {
            Some(o) => self.pipe.process(&self.frame, o)?,
            None => self.pipe.process(&self.frame, v)?,
        };
        Ok(Detection {
            estimate: est.clone(),
            pose: p_ra,
            time_us: t0.elapsed().as_secs_f64() * 1e6,
            exposure,
        })
    }

    /// Fills the frame buffer as the injected `fault` has it (a black frame,
    /// a frozen camera's old buffer, or a fresh render from `p_ra`) and
    /// returns the time its image was exposed, s.
    fn expose(&mut self, t: f64, p_ra: [f64; 3], fault: FrameFault) -> Result<f64, TestbedError> {
        if fault != FrameFault::Frozen {
            self.frozen_exposure = None;
        }
        match (fault, self.frozen_exposure) {
            (FrameFault::Black, _) => self.frame.fill(0),
            // The driver hands out the old buffer again.
            (FrameFault::Frozen, Some(t_old)) => return Ok(t_old),
            (FrameFault::Frozen, None) => {
                self.render(p_ra)?;
                self.frozen_exposure = Some(t);
            }
            _ => self.render(p_ra)?,
        }
        Ok(t)
    }

    /// Renders the frame seen from `p_ra` with the configured renderer.
    fn render(&mut self, p_ra: [f64; 3]) -> Result<(), TestbedError> {
        match self.renderer {
            Renderer::Reference => self.cam.render_into(p_ra, &mut self.frame)?,
            Renderer::Fast => self.cam.render_fast_into(p_ra, &mut self.frame)?,
        }
        Ok(())
    }

    /// The detection's centre line in the world: `out` is cleared and, unless
    /// lost, filled with the samples over [`CameraConfig::reference_range_m`].
    pub fn world_points(&mut self, det: &Detection, out: &mut Vec<[f64; 2]>) {
        out.clear();
        if det.estimate.status == LaneStatus::Lost {
            return;
        }
        let n = self.samples.len();
        let dx = (self.range.1 - self.range.0) / (n - 1) as f64;
        let m = det
            .estimate
            .sample_center(self.range.0, dx, &mut self.samples);
        let p = det.pose;
        let (sn, cn) = p[2].sin_cos();
        out.extend(
            self.samples[..m]
                .iter()
                .map(|q| [p[0] + cn * q[0] - sn * q[1], p[1] + sn * q[0] + cn * q[1]]),
        );
    }
}
