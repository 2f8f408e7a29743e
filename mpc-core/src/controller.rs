//! The interface every lane-keeping controller implements.

use crate::MpcError;
use vehicle_models::Path;

/// Measured vehicle state handed to a controller.
///
/// World frame: x east, y north (any right-handed ground frame), yaw
/// counter-clockwise from +x. Vehicle frame: ISO (x forward, y left).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VehicleState {
    /// Reference point (rear axle or CoG, as the plant defines) x position, metres, world frame.
    pub x: f64,
    /// Reference point y position, metres, world frame.
    pub y: f64,
    /// Heading (yaw), radians, counter-clockwise from the world x axis.
    pub yaw: f64,
    /// Longitudinal speed, m/s, vehicle frame (positive forward).
    pub v: f64,
    /// Lateral velocity at the CoG, m/s, vehicle frame (positive left).
    pub v_y: f64,
    /// Yaw rate, rad/s (positive counter-clockwise).
    pub yaw_rate: f64,
    /// Current front-wheel steering angle, radians (positive left).
    pub steer: f64,
}

impl VehicleState {
    /// The state a controller sees of a CommonRoad single-track plant
    /// (`vehicle_models::models::SingleTrack`, state
    /// `[s_x, s_y, δ, v, ψ, ψ̇, β]` at the CoG): position and yaw as they are,
    /// `v = v_ST cos β` forward and `v_y = v_ST sin β` left in the vehicle
    /// frame, the yaw rate and the actual steering angle.
    pub fn from_single_track(x: &nalgebra::SVector<f64, 7>) -> Self {
        use vehicle_models::models::st;
        Self {
            x: x[st::SX],
            y: x[st::SY],
            yaw: x[st::PSI],
            v: x[st::V] * x[st::BETA].cos(),
            v_y: x[st::V] * x[st::BETA].sin(),
            yaw_rate: x[st::YAW_RATE],
            steer: x[st::DELTA],
        }
    }

    /// `true` when every field is finite.
    pub fn is_finite(&self) -> bool {
        [
            self.x,
            self.y,
            self.yaw,
            self.v,
            self.v_y,
            self.yaw_rate,
            self.steer,
        ]
        .iter()
        .all(|v| v.is_finite())
    }
}

/// A command for the car.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Command {
    /// Front-wheel (bicycle) steering angle, radians, positive left.
    pub steer: f64,
    /// Target speed, m/s, when the controller does longitudinal control.
    pub speed: Option<f64>,
    /// Longitudinal acceleration, m/s², when the controller does longitudinal control.
    pub accel: Option<f64>,
}

/// Outcome of the optimisation (or of the control law) in one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum SolveStatus {
    /// A closed-form control law (PID, Stanley, pure pursuit, LQR): nothing to solve.
    #[default]
    NotApplicable,
    /// The unconstrained optimum satisfied every constraint and was returned
    /// without calling the interior-point solver.
    Unconstrained,
    /// The constrained QP was solved to tolerance.
    Solved,
    /// The solver stopped at reduced accuracy; its solution was used.
    SolvedInaccurate,
    /// The solver hit its iteration or time budget; the shifted previous
    /// solution (clamped to the limits) was used.
    FallbackBudget,
    /// The solver failed (infeasible, numerical error); the shifted previous
    /// solution (clamped to the limits) was used.
    FallbackFailed,
}

/// Per-step diagnostics. Buffers are preallocated by the controller and
/// refilled in place each step.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Diagnostics {
    /// What happened in the solve.
    pub status: SolveStatus,
    /// Solver iterations (0 for closed-form laws and the unconstrained fast path).
    pub iterations: u32,
    /// Wall-clock time of the step, seconds.
    pub solve_time_s: f64,
    /// Lateral error used by the controller, metres, positive when the car is left of the path.
    pub e_y: f64,
    /// Heading error used by the controller (car yaw minus path heading), radians.
    pub e_psi: f64,
    /// Predicted lateral error over the horizon, metres (empty when there is no prediction).
    pub predicted_e_y: Vec<f64>,
    /// Predicted heading error over the horizon, radians.
    pub predicted_e_psi: Vec<f64>,
    /// Planned steering angles over the horizon, radians.
    pub predicted_steer: Vec<f64>,
}

/// A lane-keeping controller.
///
/// `step` is called once per control period with the measured state and the
/// reference path ahead; it returns the command to apply now. Implementations
/// allocate nothing per step after construction.
pub trait Controller {
    /// Short name, e.g. `"mpc"`, `"pid"`.
    fn name(&self) -> &'static str;

    /// Compute the command for this period.
    ///
    /// `dt` is the control period in seconds. Errors on non-finite state,
    /// an empty path or non-positive `dt`; never panics.
    fn step(&mut self, state: &VehicleState, path: &Path, dt: f64) -> Result<Command, MpcError>;

    /// Diagnostics of the last call to [`Controller::step`].
    fn diagnostics(&self) -> &Diagnostics;

    /// Clear internal state (integrators, previous commands, warm data).
    fn reset(&mut self);
}
