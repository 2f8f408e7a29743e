//! Terminal cost: the exact infinite-horizon cost-to-go of the MPC's own
//! stage cost, including the steering-rate penalty.
//!
//! The stage cost `xᵀQx + r_ff u² + r_dd (u − u_prev)²` (deviations from the
//! equilibrium) depends on the previous input, so the cost-to-go is a
//! quadratic form in the augmented state `z = [x; u_prev]`:
//!
//! ```text
//! z⁺ = A_a z + B_a u,   A_a = [A 0; 0 0],  B_a = [B; 1]
//! ℓ(z, u) = zᵀ Q_a z + 2 zᵀ S u + R u²,
//! Q_a = diag(Q, r_dd),  S = [0; −r_dd],  R = r_ff + r_dd
//! ```
//!
//! Its DARE with cross term is solved in the equivalent form without cross
//! term (`A' = A_a − B_a R⁻¹ Sᵀ`, `Q' = Q_a − S R⁻¹ Sᵀ`, same `P`) by the
//! structured doubling algorithm (Chu, Fan, Lin & Wang 2004; the same
//! iteration as [`crate::riccati::dare`]), here on fixed-size matrices with
//! no heap allocation, because the MPC re-solves it whenever the last
//! stage changes (a new speed or curvature). The result is accepted when the
//! relative DARE residual is at most 1e-9 and the doubled closed-loop
//! matrix `A_k ≈ (A' − B_a K')^(2^k)` of the iteration has vanished (the
//! solution is the stabilising one).
//!
//! With `V_f(z_N) = z_Nᵀ P z_N` as terminal cost the horizon problem without
//! active constraints has exactly the infinite-horizon LQR solution: the
//! MPC's first input is `u = −K_a z` of the augmented LQR
//! (`tests/mpc_invariants.rs`).

use crate::MpcError;
use nalgebra::{Const, DimMin, SMatrix, SVector};

/// Cost-to-go `V(z) = zᵀ P z` split by the blocks of `z = [x; u_prev]`:
/// `xᵀ P_xx x + 2 xᵀ p_xu u_prev + p_uu u_prev²`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Terminal<const NX: usize> {
    /// State block.
    pub p_xx: SMatrix<f64, NX, NX>,
    /// State–input cross block.
    pub p_xu: SVector<f64, NX>,
    /// Input block.
    pub p_uu: f64,
}

impl<const NX: usize> Terminal<NX> {
    /// `V_f = xᵀ diag(q) x` (no cross terms): the fallback when the DARE fails.
    pub fn diagonal(q: &SVector<f64, NX>) -> Self {
        Self {
            p_xx: SMatrix::from_diagonal(q),
            p_xu: SVector::zeros(),
            p_uu: 0.0,
        }
    }
}

/// Most doubling steps.
const MAX_DOUBLINGS: usize = 60;
/// Relative step tolerance of the doubling iteration.
const STEP_TOL: f64 = 1e-15;
/// Largest accepted relative DARE residual.
const RESIDUAL_TOL: f64 = 1e-9;

/// The augmented system `(A', B_a, Q', R)` of the module docs. `NA = NX + 1`.
#[allow(clippy::type_complexity)]
pub fn augmented<const NX: usize, const NA: usize>(
    a: &SMatrix<f64, NX, NX>,
    b: &SVector<f64, NX>,
    q: &SVector<f64, NX>,
    r_ff: f64,
    r_dd: f64,
) -> Result<
    (
        SMatrix<f64, NA, NA>,
        SVector<f64, NA>,
        SMatrix<f64, NA, NA>,
        f64,
    ),
    MpcError,
> {
    if NA != NX + 1 {
        return Err(MpcError::InvalidConfig(
            "terminal: augmented size must be NX + 1".into(),
        ));
    }
    let r = r_ff + r_dd;
    if !(r.is_finite() && r > 0.0 && r_dd >= 0.0) {
        return Err(MpcError::InvalidConfig(format!(
            "terminal: input weights r_ff = {r_ff}, r_dd = {r_dd} must give r_ff + r_dd > 0"
        )));
    }
    let mut aa = SMatrix::<f64, NA, NA>::zeros();
    aa.fixed_view_mut::<NX, NX>(0, 0).copy_from(a);
    let mut ba = SVector::<f64, NA>::zeros();
    ba.fixed_rows_mut::<NX>(0).copy_from(b);
    ba[NX] = 1.0;
    // A' = A_a − B_a R⁻¹ Sᵀ: Sᵀ = −r_dd e_uᵀ, so the last column becomes B_a r_dd / R.
    aa.set_column(NX, &(ba * (r_dd / r)));
    let mut qa = SMatrix::<f64, NA, NA>::zeros();
    for i in 0..NX {
        qa[(i, i)] = q[i];
    }
    qa[(NX, NX)] = r_dd * r_ff / r;
    Ok((aa, ba, qa, r))
}

/// Terminal cost of the module docs for the stage `(a, b)`, state weight
/// diagonal `q`, input weights `r_ff`, `r_dd`. `NA` must be `NX + 1`.
///
/// # Errors
/// [`MpcError::InvalidConfig`] for bad weights or sizes,
/// [`MpcError::Numerical`] when the iteration does not converge to a
/// stabilising solution with a small residual.
pub fn terminal<const NX: usize, const NA: usize>(
    a: &SMatrix<f64, NX, NX>,
    b: &SVector<f64, NX>,
    q: &SVector<f64, NX>,
    r_ff: f64,
    r_dd: f64,
) -> Result<Terminal<NX>, MpcError>
where
    Const<NA>: DimMin<Const<NA>, Output = Const<NA>>,
{
    let (aa, ba, qa, r) = augmented::<NX, NA>(a, b, q, r_ff, r_dd)?;
    let p = sda(&aa, &ba, &qa, r)?;
    Ok(Terminal {
        p_xx: p.fixed_view::<NX, NX>(0, 0).into_owned(),
        p_xu: p.fixed_view::<NX, 1>(0, NX).into_owned(),
        p_uu: p[(NX, NX)],
    })
}

/// Stabilising solution of `P = AᵀPA − AᵀPb (r + bᵀPb)⁻¹ bᵀPA + Q` by
/// structured doubling, allocation free.
fn sda<const N: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SVector<f64, N>,
    q: &SMatrix<f64, N, N>,
    r: f64,
) -> Result<SMatrix<f64, N, N>, MpcError>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    let fail = |what: &str| MpcError::Numerical(format!("terminal DARE: {what}"));
    if !(a
        .iter()
        .chain(b.iter())
        .chain(q.iter())
        .all(|v| v.is_finite()))
    {
        return Err(fail("non-finite data"));
    }
    let eye = SMatrix::<f64, N, N>::identity();
    let mut ak = *a;
    let mut g = b * b.transpose() / r;
    let mut h = *q;
    for _ in 0..MAX_DOUBLINGS {
        let lu = (eye + g * h).lu();
        let (Some(wa), Some(wg)) = (lu.solve(&ak), lu.solve(&g)) else {
            return Err(fail("singular doubling step"));
        };
        let a_next = ak * wa;
        let g_next = g + ak * wg * ak.transpose();
        let h_next = h + ak.transpose() * h * wa;
        let g_next = (g_next + g_next.transpose()) * 0.5;
        let h_next = (h_next + h_next.transpose()) * 0.5;
        if !h_next.iter().all(|v| v.is_finite()) || !a_next.iter().all(|v| v.is_finite()) {
            return Err(fail("iteration diverged"));
        }
        let step = (h_next - h).norm();
        ak = a_next;
        g = g_next;
        h = h_next;
        if step <= STEP_TOL * (1.0 + h.norm()) {
            break;
        }
    }
    // Acceptance: the doubled closed-loop power A_k ≈ (A − bK)^(2^k) has
    // vanished (stabilising solution) and the residual is small.
    if ak.norm() > 1e-6 * (1.0 + a.norm()) {
        return Err(fail(
            "closed loop not stable (not stabilisable/detectable?)",
        ));
    }
    let pb = h * b;
    let s = r + b.dot(&pb);
    if !(s.is_finite() && s > 0.0) {
        return Err(fail("r + bᵀPb not positive"));
    }
    let k = (pb.transpose() * a) / s;
    let res = a.transpose() * h * a - h - a.transpose() * pb * k + q;
    if res.norm() > RESIDUAL_TOL * 1.0_f64.max(h.norm()).max(q.norm()) {
        return Err(fail("residual too large"));
    }
    Ok(h)
}
