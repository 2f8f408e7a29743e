//! The parts both concentric-arc fits share: the parameters, the residual and
//! its Jacobian, the conversion of the algebraic solution to the Karimäki
//! form, a small symmetric positive definite solver, and the Gauss–Newton
//! driver with step halving and one trimming pass (see [`super`]'s docs).

#![allow(clippy::needless_range_loop)] // small fixed-size algebra reads best with indices

use super::{ArcFitOptions, ConcentricFit, LaneArc};
use crate::LaneError;

/// Largest number of step halvings per Gauss–Newton iteration.
const MAX_HALVINGS: usize = 8;

/// Current parameters of the fit.
#[derive(Debug, Clone, Copy)]
pub(super) struct Params {
    pub(super) arc: LaneArc,
    pub(super) width: f64,
}

/// Residual and Jacobian row of one point: `r = d(p) − s w/2`, derivatives
/// w.r.t. `(e, θ, κ, w)`:
/// `∂d/∂e = (1 − κv)/S`, `∂d/∂θ = −u(1 − κe)/S`,
/// `∂d/∂κ = −(u² + v²)/(2S) + A²/(2S(1 + S)²)`, `S = √(1 + κA)`.
#[inline]
pub(super) fn residual_row(
    q: &Params,
    sc: (f64, f64),
    p: [f64; 2],
    side: f64,
) -> Option<(f64, [f64; 4])> {
    let arc = &q.arc;
    let (u, v) = arc.local_sc(p, sc);
    let k = arc.curvature;
    let a = k * (u * u + v * v) - 2.0 * v;
    let s2 = 1.0 + k * a;
    if s2.is_nan() || s2 <= 1e-12 {
        return None;
    }
    let s = s2.sqrt();
    let d = -a / (1.0 + s);
    let de = (1.0 - k * v) / s;
    let dth = -u * (1.0 - k * arc.offset) / s;
    let dk = -(u * u + v * v) / (2.0 * s) + a * a / (2.0 * s * (1.0 + s) * (1.0 + s));
    Some((d - side * 0.5 * q.width, [de, dth, dk, -side * 0.5]))
}

/// `∂d/∂y` at `p` (the `y` component of the unit normal of the arc's
/// distance field): `(−κu sin θ + (1 − κv) cos θ) / S`; 1 where the distance
/// is not smooth (at the centre).
#[inline]
pub(super) fn distance_dy(arc: &LaneArc, sc: (f64, f64), p: [f64; 2]) -> f64 {
    let (u, v) = arc.local_sc(p, sc);
    let k = arc.curvature;
    let s2 = k * k * u * u + (1.0 - k * v) * (1.0 - k * v);
    if s2 > 1e-24 {
        (-k * u * sc.0 + (1.0 - k * v) * sc.1) / s2.sqrt()
    } else {
        1.0
    }
}

/// The algebraic solution `a(x'²+y'²) + b x' + y' + c_s = 0` in coordinates
/// centred at `m` (`c = [c_left, c_right]` with both sides, `[c, _]` with
/// one), converted to the Karimäki form about the origin. `width` is the
/// fixed width of a one-sided fit (`None`: both sides); `left` says which
/// side a one-sided fit saw.
pub(super) fn conic_to_params(
    a: f64,
    b: f64,
    c: [f64; 2],
    m: [f64; 2],
    width: Option<f64>,
    left: bool,
) -> Option<Params> {
    let [mx, my] = m;
    // Back to the origin: a|p − m|² + b(x − mx) + (y − my) + c = 0
    //  → a|p|² + (b − 2a mx) x + (1 − 2a my) y + (a|m|² − b mx − my + c) = 0.
    let ny = 1.0 - 2.0 * a * my;
    if ny.is_nan() || ny.abs() <= 1e-12 {
        return None;
    }
    let a0 = a / ny;
    let b0 = (b - 2.0 * a * mx) / ny;
    let to_arc = |c: f64| -> Option<LaneArc> {
        let d0 = (a * (mx * mx + my * my) - b * mx - my + c) / ny;
        // Karimäki: θ = atan(−b), g = 1/√(1 − 4cos²θ a d), κ = −2 g cosθ a, e = 2 g cosθ d/(1 + g).
        let th = (-b0).atan();
        let ct = th.cos();
        let disc = 1.0 - 4.0 * ct * ct * a0 * d0;
        if disc.is_nan() || disc <= 0.0 {
            return None;
        }
        let gg = 1.0 / disc.sqrt();
        let arc = LaneArc {
            offset: 2.0 * gg * ct * d0 / (1.0 + gg),
            heading: th,
            curvature: -2.0 * gg * ct * a0,
        };
        arc.is_finite().then_some(arc)
    };
    match width {
        None => {
            let l = to_arc(c[0])?;
            let r = to_arc(c[1])?;
            // e_l = e − w/2, e_r = e + w/2.
            let w = r.offset - l.offset;
            let e = 0.5 * (l.offset + r.offset);
            // Centre curvature from the left line: κ = κ_l / (1 + κ_l w/2), and from the right.
            let kl = l.curvature / (1.0 + l.curvature * 0.5 * w);
            let kr = r.curvature / (1.0 - r.curvature * 0.5 * w);
            let arc = LaneArc {
                offset: e,
                heading: l.heading,
                curvature: 0.5 * (kl + kr),
            };
            (arc.is_finite() && w.is_finite()).then_some(Params { arc, width: w })
        }
        Some(w) => {
            let line = to_arc(c[0])?;
            // The single line is w/2 left (left side given) or right of the centre.
            let arc = line.shifted(if left { -0.5 * w } else { 0.5 * w })?;
            Some(Params { arc, width: w })
        }
    }
}

/// Solves `H x = g` for the leading `n × n` block of a symmetric positive
/// (semi)definite `H` by Cholesky on the unit-diagonal scaled matrix. `None`
/// when a scaled pivot falls below `1e-13` (rank deficient to working
/// precision) or anything is not finite.
pub(super) fn solve_spd(h: &[[f64; 4]; 4], g: &[f64; 4], n: usize) -> Option<[f64; 4]> {
    let mut d = [0.0; 4];
    for i in 0..n {
        let hii = h[i][i];
        if !(hii.is_finite() && hii > 0.0) {
            return None;
        }
        d[i] = hii.sqrt();
    }
    let mut l = [[0.0f64; 4]; 4];
    for i in 0..n {
        for j in 0..=i {
            let mut s = h[i][j] / (d[i] * d[j]);
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            if i == j {
                if s.is_nan() || s <= 1e-13 {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    let mut y = [0.0; 4];
    for i in 0..n {
        let mut s = g[i] / d[i];
        for k in 0..i {
            s -= l[i][k] * y[k];
        }
        y[i] = s / l[i][i];
    }
    let mut x = [0.0; 4];
    for i in (0..n).rev() {
        let mut s = y[i];
        for k in i + 1..n {
            s -= l[k][i] * x[k];
        }
        x[i] = s / l[i][i];
    }
    for i in 0..n {
        x[i] /= d[i];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// What the fit driver needs from a data representation (the points one by
/// one, or their row runs).
pub(super) trait FitData {
    /// Algebraic start (`width`: the fixed width of a one-sided fit).
    fn algebraic_start(&self, width: Option<f64>) -> Option<Params>;
    /// The Gauss–Newton step (`np` = 3 or 4 unknowns), solving `J δ ≈ −r`.
    fn step(&self, q: &Params, np: usize) -> Option<[f64; 4]>;
    /// The weighted sum of squared residuals minimised.
    fn cost(&self, q: &Params) -> f64;
    /// `(Σ w r², Σ w, points)` of the pixel residuals, for the RMS.
    fn stats(&self, q: &Params) -> (f64, f64, usize);
    /// Keeps only the points within `limit` of `q`'s lines; returns how many.
    fn trim(&mut self, q: &Params, limit: f64) -> usize;
}

/// Gauss–Newton with step halving from `start`; returns the params and iterations.
fn gauss_newton<D: FitData>(
    start: Params,
    data: &D,
    fit_width: bool,
    opts: &ArcFitOptions,
    extent: f64,
) -> (Params, usize) {
    let np = if fit_width { 4 } else { 3 };
    let mut q = start;
    let mut c = data.cost(&q);
    let mut it = 0;
    while it < opts.max_iterations {
        it += 1;
        let Some(delta) = data.step(&q, np) else {
            break;
        };
        let mut step = 1.0;
        let mut accepted = false;
        let c_before = c;
        let size = (delta[0].abs())
            .max(delta[1].abs() * extent)
            .max(delta[2].abs() * extent * extent)
            .max(if fit_width { delta[3].abs() } else { 0.0 });
        if size <= opts.tolerance.max(1e-15) {
            break; // converged: the full step is negligible
        }
        for h in 0..MAX_HALVINGS {
            let cand = Params {
                arc: LaneArc {
                    offset: q.arc.offset + step * delta[0],
                    heading: q.arc.heading + step * delta[1],
                    curvature: q.arc.curvature + step * delta[2],
                },
                width: if fit_width {
                    q.width + step * delta[3]
                } else {
                    q.width
                },
            };
            let cc = data.cost(&cand);
            if cc.is_finite() && cand.arc.is_finite() && cc <= c {
                q = cand;
                c = cc;
                accepted = true;
                break;
            }
            // The full step at the minimum, within round-off: converged.
            if h == 0 && cc.is_finite() && cc <= c * (1.0 + 1e-10) {
                break;
            }
            step *= 0.5;
        }
        // Converged: no decrease, a negligible step, or a relative cost
        // decrease at round-off level.
        if !accepted || step * size <= opts.tolerance.max(1e-15) || c_before - c <= 1e-10 * c_before
        {
            break;
        }
    }
    (q, it)
}

/// The whole fit on prepared data: algebraic start, Gauss–Newton, one
/// trimming pass and its refit, final checks.
pub(super) fn run_fit<D: FitData>(
    data: &mut D,
    fixed_width: Option<f64>,
    opts: &ArcFitOptions,
    extent: f64,
) -> Result<ConcentricFit, LaneError> {
    let both = fixed_width.is_none();
    let start = data.algebraic_start(fixed_width).ok_or_else(|| {
        LaneError::Numerical("fit_concentric: degenerate point set (algebraic fit failed)".into())
    })?;
    let (mut q, mut iterations) = gauss_newton(start, data, both, opts, extent);
    let (c, sw, mut used) = data.stats(&q);
    let mut rms = (c / sw.max(f64::MIN_POSITIVE)).sqrt();
    if opts.trim_sigma > 0.0 {
        let kept = data.trim(&q, (opts.trim_sigma * rms).max(opts.trim_floor));
        if kept < used && kept >= if both { 5 } else { 3 } {
            let (q2, it2) = gauss_newton(q, data, both, opts, extent);
            let (c2, sw2, u2) = data.stats(&q2);
            if q2.arc.is_finite() && u2 > 0 && sw2 > 0.0 {
                q = q2;
                rms = (c2 / sw2).sqrt();
                used = u2;
            }
            iterations += it2;
        }
    }
    let ok = q.arc.is_finite()
        && q.width.is_finite()
        && rms.is_finite()
        && q.arc.heading.abs() < std::f64::consts::FRAC_PI_2;
    if !ok {
        return Err(LaneError::Numerical(
            "fit_concentric: the fit did not converge to a forward-heading arc".into(),
        ));
    }
    Ok(ConcentricFit {
        center: q.arc,
        width: q.width,
        rms,
        used,
        iterations,
    })
}
