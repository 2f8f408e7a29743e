//! The infinite-horizon LQR law the unconstrained MPC must equal on a
//! straight road (shared by `mpc_invariants.rs` and `mpc_speed_grid.rs`).
#![allow(clippy::unwrap_used)]

use mpc_core::mpc::MpcWeights;
use mpc_core::riccati::dare;
use nalgebra::{SMatrix, SVector};

/// Infinite-horizon LQR of the input-augmented model `z = [x; u_prev]` of
/// the stage `x⁺ = A x + B u` (stage cost `xᵀQx + r_ff u² + r_dd (u −
/// u_prev)²`, `Q = diag(q)`): the input at `x`, `u_prev`. The cross term is
/// removed by the textbook transformation `u = v − R⁻¹Sᵀz` before
/// `mpc_core::riccati::dare` (checked against scipy in `tests/riccati.rs`).
pub fn augmented_lqr<const NX: usize, const NA: usize>(
    a: &SMatrix<f64, NX, NX>,
    b: &SVector<f64, NX>,
    q: &SVector<f64, NX>,
    w: &MpcWeights,
    x: &SVector<f64, NX>,
    u_prev: f64,
) -> f64 {
    assert_eq!(NA, NX + 1);
    let (r_ff, r_dd) = (w.r_delta_ff, w.r_ddelta);
    let mut aa = SMatrix::<f64, NA, NA>::zeros();
    aa.fixed_view_mut::<NX, NX>(0, 0).copy_from(a);
    let mut bb = SMatrix::<f64, NA, 1>::zeros();
    bb.fixed_view_mut::<NX, 1>(0, 0).copy_from(b);
    bb[NX] = 1.0;
    let mut qa = SMatrix::<f64, NA, NA>::zeros();
    for i in 0..NX {
        qa[(i, i)] = q[i];
    }
    qa[(NX, NX)] = r_dd;
    let mut s = SMatrix::<f64, NA, 1>::zeros();
    s[NX] = -r_dd;
    let r = r_ff + r_dd;
    let sol = dare(
        &(aa - bb * s.transpose() / r),
        &bb,
        &(qa - s * s.transpose() / r),
        &SMatrix::<f64, 1, 1>::new(r),
    )
    .unwrap();
    let k = sol.k + s.transpose() / r;
    let mut z = SVector::<f64, NA>::zeros();
    z.fixed_rows_mut::<NX>(0).copy_from(x);
    z[NX] = u_prev;
    -(k * z)[0]
}
