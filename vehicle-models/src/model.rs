//! The continuous-time model interface shared by every vehicle model.

use nalgebra::{SMatrix, SVector};

/// A continuous-time model `ẋ = f(x, u)` with `NX` states and `NU` inputs.
///
/// Implementations are pure: `derivatives` has no side effects and allocates
/// nothing. Units and the meaning of each index are documented on each model.
pub trait Model<const NX: usize, const NU: usize> {
    /// Time derivative `ẋ = f(x, u)` of the state (units of each state per second).
    fn derivatives(&self, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> SVector<f64, NX>;

    /// Analytic Jacobians `(∂f/∂x, ∂f/∂u)` at `(x, u)`, for linearisation along
    /// a trajectory.
    fn jacobians(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> (SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>);
}
