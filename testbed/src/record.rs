//! What a closed-loop run records: one row per control period.
//!
//! Frames: world `x`, `y` (m) and `yaw` (rad, counter-clockwise from +x) of
//! the plant's centre of gravity (the CommonRoad single-track state's
//! reference point). Errors are against the scenario's *true* centre line:
//! `e_y` positive when the CoG is left of the centre line, `e_psi` = car yaw
//! minus path heading, wrapped to (−π, π].

use serde::{Deserialize, Serialize};

use crate::faults::SafeStopReport;

/// Lane-detection status of a control period, as recorded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum LaneState {
    /// Ground-truth perception: no detector involved.
    #[default]
    Truth,
    /// Both lines detected.
    Ok,
    /// One line detected, the other inferred from the lane width.
    OneSide,
    /// No line measured this frame: the tracker's motion-model prediction
    /// (its covariance still within the lost bound) is the reference.
    Predicted,
    /// No lane found; the controller keeps the last reference.
    Lost,
    /// No new frame this period (between frames, dropped or still in flight);
    /// the last reference is kept.
    NoFrame,
    /// A detection of a frame no newer than the last one used (a frozen
    /// camera repeats its old frame and timestamp): not used, the last
    /// reference is kept.
    Stale,
}

impl LaneState {
    /// Lower-case name used in CSV files (`truth`, `ok`, `one-side`, `predicted`, `lost`, `no-frame`, `stale`).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Truth => "truth",
            Self::Ok => "ok",
            Self::OneSide => "one-side",
            Self::Predicted => "predicted",
            Self::Lost => "lost",
            Self::NoFrame => "no-frame",
            Self::Stale => "stale",
        }
    }
}

/// Time series of one run, column-wise; every column has the same length
/// (one entry per control period, sampled before the controller runs).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TimeSeries {
    /// Simulated time, s.
    pub t: Vec<f64>,
    /// CoG x, world frame, m.
    pub x: Vec<f64>,
    /// CoG y, world frame, m.
    pub y: Vec<f64>,
    /// Yaw, rad (counter-clockwise from world +x, unwrapped).
    pub yaw: Vec<f64>,
    /// Speed (magnitude at the CoG), m/s.
    pub v: Vec<f64>,
    /// Actual front steering angle of the plant, rad (left positive).
    pub steer: Vec<f64>,
    /// Commanded steering angle, rad (left positive).
    pub steer_cmd: Vec<f64>,
    /// Yaw rate, rad/s (counter-clockwise positive).
    pub yaw_rate: Vec<f64>,
    /// Arc length of the CoG's projection on the true centre line, m.
    pub s: Vec<f64>,
    /// True lateral error of the CoG from the centre line, m (left positive).
    pub e_y: Vec<f64>,
    /// True heading error, rad (car yaw minus path heading).
    pub e_psi: Vec<f64>,
    /// Lateral error the controller saw (its own estimate from the
    /// perceived reference), m; NaN when the controller reports none.
    pub e_y_perceived: Vec<f64>,
    /// Lane-detection status of the period.
    pub lane: Vec<LaneState>,
    /// Controller solve status (`Debug` name of `mpc_core::SolveStatus`, e.g. `Solved`).
    pub solve_status: Vec<String>,
    /// Wall-clock time of the controller step, µs.
    pub step_time_us: Vec<f64>,
    /// Wall-clock time of lane detection on the frame processed in this
    /// period, µs; NaN when no frame was processed (truth perception, between frames).
    pub perception_time_us: Vec<f64>,
    /// Status of the frame processed in this period (`NoFrame` when none).
    /// Unlike [`Self::lane`] it is not delayed by the latency. The `frame_*`
    /// columns are the perception's accuracy record; they are kept in
    /// memory only (not in the CSV or JSON output).
    #[serde(skip)]
    pub frame_status: Vec<LaneState>,
    /// The processed frame's lateral offset at the REAR AXLE of the pose it
    /// was taken from, m (left +; NaN when no frame or lost).
    #[serde(skip)]
    pub frame_e_y: Vec<f64>,
    /// Its standard deviation from the tracker's covariance, m (NaN without).
    #[serde(skip)]
    pub frame_e_y_std: Vec<f64>,
    /// The processed frame's heading error (car minus lane) at the rear axle, rad.
    #[serde(skip)]
    pub frame_e_psi: Vec<f64>,
    /// Its standard deviation, rad.
    #[serde(skip)]
    pub frame_e_psi_std: Vec<f64>,
    /// True lateral offset of the rear axle of that pose from the centre line, m.
    #[serde(skip)]
    pub frame_true_e_y: Vec<f64>,
    /// True heading error at that pose, rad.
    #[serde(skip)]
    pub frame_true_e_psi: Vec<f64>,
}

impl TimeSeries {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// `true` when there are no rows.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Reserves room for `n` more rows in every column.
    pub fn reserve(&mut self, n: usize) {
        for c in [
            &mut self.t,
            &mut self.x,
            &mut self.y,
            &mut self.yaw,
            &mut self.v,
            &mut self.steer,
            &mut self.steer_cmd,
            &mut self.yaw_rate,
            &mut self.s,
            &mut self.e_y,
            &mut self.e_psi,
            &mut self.e_y_perceived,
            &mut self.step_time_us,
            &mut self.perception_time_us,
            &mut self.frame_e_y,
            &mut self.frame_e_y_std,
            &mut self.frame_e_psi,
            &mut self.frame_e_psi_std,
            &mut self.frame_true_e_y,
            &mut self.frame_true_e_psi,
        ] {
            c.reserve(n);
        }
        self.lane.reserve(n);
        self.frame_status.reserve(n);
        self.solve_status.reserve(n);
    }
}

impl TimeSeries {
    /// Appends the frame columns of one period: the processed frame's
    /// detection with the true rear-axle errors of its pose, or none.
    pub(crate) fn push_frame(
        &mut self,
        frame: Option<(
            &crate::perception::Detection,
            Option<vehicle_models::path::FrenetPose>,
        )>,
    ) {
        let nan = f64::NAN;
        let Some((d, truth)) = frame else {
            self.frame_status.push(LaneState::NoFrame);
            for c in [
                &mut self.frame_e_y,
                &mut self.frame_e_y_std,
                &mut self.frame_e_psi,
                &mut self.frame_e_psi_std,
                &mut self.frame_true_e_y,
                &mut self.frame_true_e_psi,
            ] {
                c.push(nan);
            }
            return;
        };
        let e = &d.estimate;
        let (status, seen) = match e.status {
            lanekit::search::LaneStatus::Ok => (LaneState::Ok, true),
            lanekit::search::LaneStatus::OneSide => (LaneState::OneSide, true),
            lanekit::search::LaneStatus::Predicted => (LaneState::Predicted, true),
            lanekit::search::LaneStatus::Lost => (LaneState::Lost, false),
        };
        let (se, sp) = e.offset_heading_std().unwrap_or((nan, nan));
        self.frame_status.push(status);
        self.frame_e_y
            .push(if seen { e.lateral_offset } else { nan });
        self.frame_e_y_std.push(if seen { se } else { nan });
        self.frame_e_psi
            .push(if seen { e.heading_error } else { nan });
        self.frame_e_psi_std.push(if seen { sp } else { nan });
        self.frame_true_e_y.push(truth.map_or(nan, |t| t.e_y));
        self.frame_true_e_psi.push(truth.map_or(nan, |t| t.e_psi));
    }
}

/// One closed-loop run: what was run, and what happened.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Run {
    /// Scenario name.
    pub scenario: String,
    /// Controller name (`mpc`, `pid`, `stanley`, `pure-pursuit`, `lqr`).
    pub controller: String,
    /// Perception name (`truth` or `camera`).
    pub perception: String,
    /// Renderer of the camera frames (`reference` or `fast`); `None` under
    /// truth perception.
    #[serde(default)]
    pub renderer: Option<String>,
    /// Nominal speed of the run, m/s.
    pub speed_mps: f64,
    /// Random seed (noise, frame drops, sensor noise of the renderer).
    pub seed: u64,
    /// Lane width of the road (distance between line centres), m.
    pub lane_width_m: f64,
    /// Width of the car's body, m.
    pub car_width_m: f64,
    /// A lane departure is |e_y| (CoG) above this, m: `(lane_width −
    /// car_width) / 2` (the body touches a line's centre) when the car is
    /// narrower than the lane, else `lane_width / 2` (the CoG crosses a line).
    pub departure_threshold_m: f64,
    /// Where the lane's width varies along the road (the ISO 3888-1 gates,
    /// `Scenario::lane_width_profile`): `(s m, threshold m)` pairs, the
    /// departure threshold as above for the width there, interpolated
    /// linearly in `s` and constant beyond the ends; empty = the constant
    /// [`Run::departure_threshold_m`] everywhere.
    #[serde(default)]
    pub departure_profile: Vec<(f64, f64)>,
    /// Length of the true centre line, m.
    pub path_length_m: f64,
    /// `true` when the run reached the end of the road (open paths) or the
    /// scenario's duration (closed tracks) without leaving the road
    /// (|e_y| above one lane width), a controller error or a non-finite state.
    pub completed: bool,
    /// Why the run stopped early, if it did.
    pub abort_reason: Option<String>,
    /// The recorded rows.
    pub series: TimeSeries,
    /// The true centre line (world m, `[x, y]`), for trajectory plots.
    pub reference: Vec<[f64; 2]>,
    /// The supervisor's safe stop, when it stopped the car ([`crate::faults`]).
    #[serde(default)]
    pub safe_stop: Option<SafeStopReport>,
}
