//! Sparse formulation: inputs, states and lane slacks are all variables; the
//! dynamics are banded equality constraints. The CSC patterns of `P` and `A`
//! are generated once by the same emitter functions that write the numbers
//! each step, so the patterns can never drift apart.
//!
//! Variable layout: `[δ_0 … δ_{N−1}, x_1 … x_N, σ_1 … σ_N]`.

// Index loops mirror the maths (stage k, row i, column j).
#![allow(clippy::needless_range_loop)]

use super::model::Stage;
use super::problem::ProblemData;
use super::qp::{QpSettings, SparseQp};
use crate::MpcError;
use clarabel::algebra::CscMatrix;
use nalgebra::{SMatrix, SVector};

/// Slot → CSC-position map built from a list of `(row, col)` entries.
fn csc_with_map(m: usize, n: usize, entries: &[(usize, usize)]) -> (CscMatrix<f64>, Vec<usize>) {
    let mut order: Vec<usize> = (0..entries.len()).collect();
    order.sort_by_key(|&s| (entries[s].1, entries[s].0));
    let mut colptr = vec![0usize; n + 1];
    let mut rowval = Vec::with_capacity(entries.len());
    let mut map = vec![0usize; entries.len()];
    for (pos, &s) in order.iter().enumerate() {
        let (r, c) = entries[s];
        colptr[c + 1] += 1;
        rowval.push(r);
        map[s] = pos;
    }
    for c in 0..n {
        colptr[c + 1] += colptr[c];
    }
    let nnz = rowval.len();
    (CscMatrix::new(m, n, colptr, rowval, vec![0.0; nnz]), map)
}

/// Preallocated sparse QP.
#[derive(Debug)]
pub(crate) struct Sparse<const NX: usize> {
    n: usize,
    lanes: bool,
    m_eq: usize,
    p_map: Vec<usize>,
    a_map: Vec<usize>,
    pub(crate) qp: SparseQp,
}

impl<const NX: usize> Sparse<NX> {
    fn nvar(n: usize, lanes: bool) -> usize {
        n + n * NX + if lanes { n } else { 0 }
    }
    fn ix(n: usize, k: usize, i: usize) -> usize {
        n + k * NX + i
    }

    /// Rows: `N·NX` equalities, then `2N` box, `2N` rate, and `3N` lane rows.
    fn nrows(n: usize, lanes: bool) -> (usize, usize) {
        let m_eq = n * NX;
        let m_in = 4 * n + if lanes { 3 * n } else { 0 };
        (m_eq, m_in)
    }

    pub(crate) fn new(n: usize, lanes: bool, settings: &QpSettings) -> Result<Self, MpcError> {
        let nv = Self::nvar(n, lanes);
        let (m_eq, m_in) = Self::nrows(n, lanes);
        // Dummy data with the right structure to record the patterns.
        let stages = vec![Stage::<NX>::default(); n];
        let d = ProblemData {
            stages: &stages,
            x0: SVector::zeros(),
            q_diag: SVector::zeros(),
            p_f: SMatrix::zeros(),
            p_xu: SVector::zeros(),
            p_uu: 0.0,
            r_ff: 0.0,
            r_dd: 0.0,
            u_prev: 0.0,
            steer_max: 0.0,
            rate_first: 0.0,
            rate: 0.0,
            ey: 0,
            lane: lanes.then_some(super::problem::LaneData {
                margin: 0.0,
                l1: 0.0,
                l2: 0.0,
            }),
        };
        let mut pe = Vec::new();
        Self::emit_p(n, lanes, &d, &mut |r, c, _| pe.push((r, c)));
        let mut ae = Vec::new();
        Self::emit_a(n, lanes, &d, &mut |r, c, _| ae.push((r, c)));
        let (pc, p_map) = csc_with_map(nv, nv, &pe);
        let (ac, a_map) = csc_with_map(m_eq + m_in, nv, &ae);
        let qp = SparseQp::new(pc, ac, m_eq, settings)?;
        Ok(Self {
            n,
            lanes,
            m_eq,
            p_map,
            a_map,
            qp,
        })
    }

    /// Upper triangle of P, in a fixed order.
    fn emit_p(
        n: usize,
        lanes: bool,
        d: &ProblemData<'_, NX>,
        f: &mut impl FnMut(usize, usize, f64),
    ) {
        for k in 0..n {
            let diag = d.r_ff + if k + 1 < n { 2.0 } else { 1.0 } * d.r_dd;
            f(k, k, diag + if k + 1 == n { d.p_uu } else { 0.0 });
            if k + 1 < n {
                f(k, k + 1, -d.r_dd);
            }
        }
        // Terminal cross block between δ_{N−1} and x_N.
        for i in 0..NX {
            f(n - 1, Self::ix(n, n - 1, i), d.p_xu[i]);
        }
        for k in 0..n {
            let w = d.weight(k);
            for c in 0..NX {
                for r in 0..=c {
                    f(Self::ix(n, k, r), Self::ix(n, k, c), w[(r, c)]);
                }
            }
        }
        if lanes {
            let l2 = d.lane.map(|l| l.l2).unwrap_or(0.0);
            for k in 0..n {
                let s = n + n * NX + k;
                f(s, s, l2);
            }
        }
    }

    /// A in clarabel form (A x + s = b), in a fixed order.
    fn emit_a(
        n: usize,
        lanes: bool,
        d: &ProblemData<'_, NX>,
        f: &mut impl FnMut(usize, usize, f64),
    ) {
        let st = d.stages;
        // Dynamics: x_{k+1} − A_k x_k − B_k u_k = w_k.
        for k in 0..n {
            for i in 0..NX {
                let row = k * NX + i;
                f(row, k, -st[k].b[i]);
                f(row, Self::ix(n, k, i), 1.0);
                if k > 0 {
                    for j in 0..NX {
                        f(row, Self::ix(n, k - 1, j), -st[k].a[(i, j)]);
                    }
                }
            }
        }
        let m_eq = n * NX;
        // Box: u_k ≤ δmax, −u_k ≤ δmax.
        for k in 0..n {
            f(m_eq + k, k, 1.0);
            f(m_eq + n + k, k, -1.0);
        }
        // Rate: ±(u_k − u_{k−1}) ≤ ρ_k.
        let r0 = m_eq + 2 * n;
        for k in 0..n {
            f(r0 + k, k, 1.0);
            f(r0 + n + k, k, -1.0);
            if k > 0 {
                f(r0 + k, k - 1, -1.0);
                f(r0 + n + k, k - 1, 1.0);
            }
        }
        if lanes {
            let l0 = m_eq + 4 * n;
            for k in 0..n {
                let s = n + n * NX + k;
                let ey = Self::ix(n, k, d.ey);
                f(l0 + k, ey, 1.0);
                f(l0 + k, s, -1.0);
                f(l0 + n + k, ey, -1.0);
                f(l0 + n + k, s, -1.0);
                f(l0 + 2 * n + k, s, -1.0);
            }
        }
    }

    /// Write this step's numbers (no allocation).
    pub(crate) fn build(&mut self, d: &ProblemData<'_, NX>) {
        let (n, lanes) = (self.n, self.lanes);
        {
            let map = &self.p_map;
            let pv = self.qp.p_values_mut();
            let mut slot = 0;
            Self::emit_p(n, lanes, d, &mut |_, _, v| {
                pv[map[slot]] = v;
                slot += 1;
            });
        }
        {
            let map = &self.a_map;
            let av = self.qp.a_values_mut();
            let mut slot = 0;
            Self::emit_a(n, lanes, d, &mut |_, _, v| {
                av[map[slot]] = v;
                slot += 1;
            });
        }
        let st = d.stages;
        {
            let q = self.qp.q_mut();
            q.fill(0.0);
            for k in 0..n {
                q[k] = -d.r_ff * st[k].delta_ref;
            }
            q[0] -= d.r_dd * d.u_prev;
            for k in 0..n {
                let gq = -(d.weight(k) * d.x_ref(k));
                for i in 0..NX {
                    q[Self::ix(n, k, i)] = gq[i];
                }
            }
            // Terminal cross terms (module `problem` docs).
            let (xr, ur) = (d.x_ref(n - 1), st[n - 1].delta_ref);
            q[n - 1] -= d.p_uu * ur + d.p_xu.dot(&xr);
            for i in 0..NX {
                q[Self::ix(n, n - 1, i)] -= d.p_xu[i] * ur;
            }
            if let Some(l) = d.lane {
                for k in 0..n {
                    q[n + n * NX + k] = 0.5 * l.l1;
                }
            }
        }
        let m_eq = self.m_eq;
        let b = self.qp.b_mut();
        for k in 0..n {
            let rhs = if k == 0 {
                st[0].a * d.x0 + st[0].w
            } else {
                st[k].w
            };
            for i in 0..NX {
                b[k * NX + i] = rhs[i];
            }
        }
        for k in 0..n {
            b[m_eq + k] = d.steer_max;
            b[m_eq + n + k] = d.steer_max;
            let rb = d.rate_bound(k);
            let r0 = m_eq + 2 * n;
            if k == 0 {
                b[r0] = d.u_prev + rb;
                b[r0 + n] = -d.u_prev + rb;
            } else {
                b[r0 + k] = rb;
                b[r0 + n + k] = rb;
            }
        }
        if let Some(l) = d.lane {
            let l0 = m_eq + 4 * n;
            for k in 0..n {
                b[l0 + k] = l.margin;
                b[l0 + n + k] = l.margin;
                b[l0 + 2 * n + k] = 0.0;
            }
        }
    }
}
