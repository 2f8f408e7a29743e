//! Condensed formulation: the states are eliminated, the decision variables
//! are the (blocked) steering inputs plus one lane slack per stage.
//!
//! Condensing costs `O(N² n_x²)`: the forward sweeps of the sensitivities
//! `Γ_{k,j} = ∂x_{k+1}/∂δ_j`, then the Hessian `H_ij = Γ_{j,i}ᵀ S_j B_j`
//! (`i ≤ j`) from the cost-to-go of the state weights,
//! `S_k = W_k + A_{k+1}ᵀ S_{k+1} A_{k+1}`.

// Index loops mirror the maths (stage k, row i, column j).
#![allow(clippy::needless_range_loop)]

use super::problem::ProblemData;
use super::qp::{DenseQp, QpSettings};
use crate::MpcError;
use nalgebra::{DMatrix, SMatrix, SVector};

/// Preallocated condensed QP (cache + solver).
#[derive(Debug)]
pub(crate) struct Condensed<const NX: usize> {
    n: usize,
    nb: usize,
    block_of: Vec<usize>,
    block_start: Vec<usize>,
    lanes: bool,
    /// `gamma[k * n + j] = ∂x_{k+1}/∂δ_j` (zero for j > k).
    gamma: Vec<SVector<f64, NX>>,
    xfree: Vec<SVector<f64, NX>>,
    /// `S_k B_k` of the Hessian build (cost-to-go of the state weights times `B`).
    sb: Vec<SVector<f64, NX>>,
    h: DMatrix<f64>,
    g: Vec<f64>,
    /// Bits of everything the sensitivities, the Hessian and the lane rows
    /// of `A` depend on (stage `A_k`, `B_k`, weights, terminal cost), as of
    /// the last build that computed them.
    h_key: Vec<u64>,
    h_valid: bool,
    pub(crate) qp: DenseQp,
}

impl<const NX: usize> Condensed<NX> {
    /// `blocks`: block lengths (empty = none); `lanes`: add slacks and lane rows.
    pub(crate) fn new(
        n: usize,
        blocks: &[usize],
        lanes: bool,
        settings: &QpSettings,
    ) -> Result<Self, MpcError> {
        let mut block_of = Vec::with_capacity(n);
        let mut block_start = Vec::new();
        if blocks.is_empty() {
            for k in 0..n {
                block_of.push(k);
                block_start.push(k);
            }
        } else {
            for (b, &len) in blocks.iter().enumerate() {
                block_start.push(block_of.len());
                for _ in 0..len {
                    block_of.push(b);
                }
            }
        }
        if block_of.len() != n {
            return Err(MpcError::InvalidConfig(
                "move blocking does not cover the horizon".into(),
            ));
        }
        let nb = block_start.len();
        let ns = if lanes { n } else { 0 };
        let nv = nb + ns;
        let m = 2 * nb + if lanes { 3 * n } else { 0 };
        let mut pat = DMatrix::from_element(m, nv, false);
        let mut lo = vec![0.0; m];
        let mut up = vec![0.0; m];
        for b in 0..nb {
            pat[(b, b)] = true;
            pat[(nb + b, b)] = true;
            if b > 0 {
                pat[(nb + b, b - 1)] = true;
            }
        }
        if lanes {
            for k in 0..n {
                let r_up = 2 * nb + k;
                let r_lo = 2 * nb + n + k;
                let r_s = 2 * nb + 2 * n + k;
                for b in 0..=block_of[k] {
                    pat[(r_up, b)] = true;
                    pat[(r_lo, b)] = true;
                }
                pat[(r_up, nb + k)] = true;
                pat[(r_lo, nb + k)] = true;
                pat[(r_s, nb + k)] = true;
                lo[r_up] = f64::NEG_INFINITY;
                up[r_lo] = f64::INFINITY;
                up[r_s] = f64::INFINITY;
            }
        }
        let qp = DenseQp::new(nv, ns, Some(&pat), m, &lo, &up, settings)?;
        // Constant part of A.
        let mut this = Self {
            n,
            nb,
            block_of,
            block_start,
            lanes,
            gamma: vec![SVector::zeros(); n * n],
            xfree: vec![SVector::zeros(); n],
            sb: vec![SVector::zeros(); n],
            h: DMatrix::zeros(n, n),
            g: vec![0.0; n],
            // Per stage A and B; q_diag, p_f, p_xu; p_uu, r_ff, r_dd, l2.
            h_key: vec![0; n * (NX * NX + NX) + NX + NX * NX + NX + 4],
            h_valid: false,
            qp,
        };
        this.fill_constant_a();
        Ok(this)
    }

    fn fill_constant_a(&mut self) {
        let nb = self.nb;
        let n = self.n;
        let lanes = self.lanes;
        let a = self.qp.a_mut();
        a.fill(0.0);
        for b in 0..nb {
            a[(b, b)] = 1.0;
            a[(nb + b, b)] = 1.0;
            if b > 0 {
                a[(nb + b, b - 1)] = -1.0;
            }
        }
        if lanes {
            for k in 0..n {
                a[(2 * nb + k, nb + k)] = -1.0;
                a[(2 * nb + n + k, nb + k)] = 1.0;
                a[(2 * nb + 2 * n + k, nb + k)] = 1.0;
            }
        }
    }

    /// Record the bits of what the Hessian depends on; `true` when they
    /// differ from the last build's (or there was none).
    fn hessian_inputs_changed(&mut self, d: &ProblemData<'_, NX>) -> bool {
        let lane_l2 = d.lane.map_or(0.0, |l| l.l2);
        // Plain slice loops (a chain of iterators over the same numbers cost
        // 3 µs a step at N = 30, more than the rest of the build).
        let mut changed = !self.h_valid;
        let mut at = 0;
        let mut put = |key: &mut [u64], vals: &[f64]| {
            let slots = &mut key[at..at + vals.len()];
            for (slot, v) in slots.iter_mut().zip(vals) {
                let bits = v.to_bits();
                changed |= *slot != bits;
                *slot = bits;
            }
            at += vals.len();
        };
        for st in d.stages {
            put(&mut self.h_key, st.a.as_slice());
            put(&mut self.h_key, st.b.as_slice());
        }
        put(&mut self.h_key, d.q_diag.as_slice());
        put(&mut self.h_key, d.p_f.as_slice());
        put(&mut self.h_key, d.p_xu.as_slice());
        put(&mut self.h_key, &[d.p_uu, d.r_ff, d.r_dd, lane_l2]);
        debug_assert_eq!(at, self.h_key.len(), "every Hessian input is keyed");
        self.h_valid = true;
        changed
    }

    /// Build the QP numbers for `d` into the dense QP (no allocation). The
    /// sensitivities, the Hessian and the lane rows of `A` are rebuilt only
    /// when what they depend on changed bit for bit (then `P` stays the
    /// same and the QP solver reuses its factor too); the free response,
    /// the gradient and the bounds are rebuilt every step.
    pub(crate) fn build(&mut self, d: &ProblemData<'_, NX>) {
        let n = self.n;
        let st = d.stages;
        // Free response.
        let mut x = d.x0;
        for k in 0..n {
            x = st[k].a * x + st[k].w;
            self.xfree[k] = x;
        }
        if self.hessian_inputs_changed(d) {
            self.build_hessian(d);
        }
        self.build_gradient(d);
        self.build_bounds(d);
    }

    /// Sensitivities `Γ`, the full-input Hessian and the blocked `P`.
    fn build_hessian(&mut self, d: &ProblemData<'_, NX>) {
        let n = self.n;
        let st = d.stages;
        // Sensitivities Γ.
        for j in 0..n {
            self.gamma[j * n + j] = st[j].b;
            for k in j + 1..n {
                self.gamma[k * n + j] = st[k].a * self.gamma[(k - 1) * n + j];
            }
        }
        // Full-input Hessian from the cost-to-go of the state weights:
        // S_k = W_k + A_{k+1}ᵀ S_{k+1} A_{k+1} (backward), then for i ≤ j
        // H_ij = Σ_{k≥j} Γ_kiᵀ W_k Γ_kj = Γ_jiᵀ S_j B_j. O(N n_x³ + N² n_x),
        // half the adjoint sweeps' O(N² n_x²) per column at N = 30.
        let mut s_next = SMatrix::<f64, NX, NX>::zeros();
        for k in (0..n).rev() {
            let s_k = if k + 1 < n {
                let a = &st[k + 1].a;
                d.weight(k) + a.transpose() * s_next * a
            } else {
                d.weight(k)
            };
            self.sb[k] = s_k * st[k].b;
            s_next = s_k;
        }
        for j in 0..n {
            let g = self.sb[j];
            for i in 0..=j {
                let v = self.gamma[j * n + i].dot(&g);
                self.h[(i, j)] = v;
                self.h[(j, i)] = v;
            }
        }
        // Input costs.
        for i in 0..n {
            self.h[(i, i)] += d.r_ff + if i + 1 < n { 2.0 } else { 1.0 } * d.r_dd;
            if i + 1 < n {
                self.h[(i, i + 1)] -= d.r_dd;
                self.h[(i + 1, i)] -= d.r_dd;
            }
        }
        // Terminal cross terms 2 e_Nᵀ p_xu (δ_{N−1} − δ̄) + p_uu (δ_{N−1} − δ̄)².
        let last = n - 1;
        for j in 0..n {
            let c = self.gamma[last * n + j].dot(&d.p_xu);
            let add = if j == last { 2.0 * c } else { c };
            self.h[(j, last)] += add;
            if j != last {
                self.h[(last, j)] += add;
            }
        }
        self.h[(last, last)] += d.p_uu;
        // Blocked Hessian.
        let nb = self.nb;
        let p = self.qp.p_mut();
        p.fill(0.0);
        if self.block_of.iter().enumerate().all(|(i, &b)| i == b) {
            // No move blocking: the blocks are the inputs.
            p.view_mut((0, 0), (n, n)).copy_from(&self.h);
        } else {
            for j in 0..n {
                let bj = self.block_of[j];
                for i in 0..n {
                    p[(self.block_of[i], bj)] += self.h[(i, j)];
                }
            }
        }
        if let Some(l) = d.lane {
            for k in 0..n {
                p[(nb + k, nb + k)] = l.l2;
            }
        }
        // Lane rows of A: e_y,k+1 = free response + Σ_j Γ_kj[e_y] δ_j.
        if self.lanes {
            let a = self.qp.a_mut();
            for k in 0..n {
                let (r_up, r_lo) = (2 * nb + k, 2 * nb + n + k);
                for b in 0..nb {
                    a[(r_up, b)] = 0.0;
                    a[(r_lo, b)] = 0.0;
                }
                for j in 0..=k {
                    let gy = self.gamma[k * n + j][d.ey];
                    let b = self.block_of[j];
                    a[(r_up, b)] += gy;
                    a[(r_lo, b)] += gy;
                }
            }
        }
    }

    /// Linear term (needs the free response and `Γ`).
    fn build_gradient(&mut self, d: &ProblemData<'_, NX>) {
        let n = self.n;
        let st = d.stages;
        let mut mu = SVector::<f64, NX>::zeros();
        for k in (0..n).rev() {
            let next = if k + 1 < n {
                st[k + 1].a.transpose() * mu
            } else {
                SVector::zeros()
            };
            mu = d.weight(k) * (self.xfree[k] - d.x_ref(k)) + next;
            self.g[k] = st[k].b.dot(&mu);
        }
        for i in 0..n {
            self.g[i] -= d.r_ff * st[i].delta_ref;
        }
        self.g[0] -= d.r_dd * d.u_prev;
        let (last, u_bar) = (n - 1, st[n - 1].delta_ref);
        for j in 0..n {
            self.g[j] -= u_bar * self.gamma[last * n + j].dot(&d.p_xu);
        }
        self.g[last] += (self.xfree[last] - d.x_ref(last)).dot(&d.p_xu) - d.p_uu * u_bar;
        let nb = self.nb;
        let q = self.qp.q_mut();
        q.fill(0.0);
        for i in 0..n {
            q[self.block_of[i]] += self.g[i];
        }
        if let Some(l) = d.lane {
            for k in 0..n {
                q[nb + k] = 0.5 * l.l1;
            }
        }
    }

    /// Box, rate and lane bounds.
    fn build_bounds(&mut self, d: &ProblemData<'_, NX>) {
        let (n, nb) = (self.n, self.nb);
        for b in 0..nb {
            let kb = self.block_start[b];
            let rb = d.rate_bound(kb);
            let (lo_r, up_r) = if b == 0 {
                (d.u_prev - rb, d.u_prev + rb)
            } else {
                (-rb, rb)
            };
            self.qp.l_mut()[b] = -d.steer_max;
            self.qp.u_mut()[b] = d.steer_max;
            self.qp.l_mut()[nb + b] = lo_r;
            self.qp.u_mut()[nb + b] = up_r;
        }
        if let (true, Some(l)) = (self.lanes, d.lane) {
            for k in 0..n {
                let (r_up, r_lo, r_s) = (2 * nb + k, 2 * nb + n + k, 2 * nb + 2 * n + k);
                let ef = self.xfree[k][d.ey];
                self.qp.u_mut()[r_up] = l.margin - ef;
                self.qp.l_mut()[r_lo] = -l.margin - ef;
                self.qp.l_mut()[r_s] = 0.0;
            }
        }
    }

    /// QP variable index holding the input of stage `k`.
    pub(crate) fn block_index(&self, k: usize) -> usize {
        self.block_of[k]
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::mpc::model::{KinematicErrorModel, Stage};
    use crate::mpc::problem::LaneData;
    use nalgebra::SMatrix;

    fn stages(n: usize, v: f64, kappa0: f64) -> Vec<Stage<3>> {
        let m = KinematicErrorModel {
            wheelbase: 0.33,
            l_r: 0.17,
            tau: 0.1,
        };
        (0..n)
            .map(|k| m.stage(v, kappa0 + 0.01 * k as f64, 0.05).unwrap())
            .collect()
    }

    fn data<'a>(st: &'a [Stage<3>], x0: [f64; 3], u_prev: f64) -> ProblemData<'a, 3> {
        ProblemData {
            stages: st,
            x0: SVector::from(x0),
            q_diag: SVector::from([1.0, 0.5, 0.0]),
            p_f: SMatrix::from_diagonal(&SVector::from([3.0, 1.0, 0.1])),
            p_xu: SVector::from([0.01, 0.02, 0.0]),
            p_uu: 0.05,
            r_ff: 0.1,
            r_dd: 1.0,
            u_prev,
            steer_max: 0.4,
            rate_first: 0.1,
            rate: 2.0,
            ey: 0,
            lane: Some(LaneData {
                margin: 0.1,
                l1: 10.0,
                l2: 200.0,
            }),
        }
    }

    fn numbers(c: &Condensed<3>) -> Vec<u64> {
        let qp = &c.qp;
        [qp.p(), qp.a()]
            .into_iter()
            .flat_map(|m| m.iter().copied().collect::<Vec<_>>())
            .chain(qp.q().iter().copied())
            .chain(qp.l().iter().copied())
            .chain(qp.u().iter().copied())
            .map(f64::to_bits)
            .collect()
    }

    /// With no input costs the Hessian is `Σ_k Γ_kᵀ W_k Γ_k`, `Γ_k` the
    /// response of `x_{k+1}` to unit inputs simulated stage by stage: the
    /// cost-to-go recursion of the build gives the definition.
    #[test]
    fn the_hessian_is_the_weighted_sum_of_simulated_input_responses() {
        let n = 15;
        let st = stages(n, 2.0, 0.3);
        let mut d = data(&st, [0.0; 3], 0.0);
        (d.r_ff, d.r_dd, d.p_uu, d.lane) = (0.0, 0.0, 0.0, None);
        d.p_xu = SVector::zeros();
        d.p_f = SMatrix::from_row_slice(&[3.0, 0.4, 0.1, 0.4, 1.0, 0.2, 0.1, 0.2, 0.5]);
        let mut c = Condensed::<3>::new(n, &[], false, &QpSettings::default()).unwrap();
        c.build(&d);
        // resp[j][k] = x_{k+1} after a unit input at stage j alone.
        let resp: Vec<Vec<SVector<f64, 3>>> = (0..n)
            .map(|j| {
                let mut x = SVector::<f64, 3>::zeros();
                (0..n)
                    .map(|k| {
                        x = st[k].a * x + st[k].b * if k == j { 1.0 } else { 0.0 };
                        x
                    })
                    .collect()
            })
            .collect();
        for i in 0..n {
            for j in 0..n {
                let want: f64 = (0..n)
                    .map(|k| (resp[i][k].transpose() * d.weight(k) * resp[j][k])[0])
                    .sum();
                let got = c.qp.p()[(i, j)];
                assert!(
                    (got - want).abs() <= 1e-12 * (1.0 + want.abs()),
                    "H[{i},{j}] {got} vs {want}"
                );
            }
        }
    }

    /// A build that reuses the cached Hessian gives bit for bit the QP of a
    /// fresh build, and a change of any stage matrix rebuilds it.
    #[test]
    fn a_reused_hessian_gives_the_qp_of_a_fresh_build() {
        let n = 12;
        let blocks = [[].as_slice(), [4, 4, 2, 2].as_slice()];
        for blocks in blocks {
            let (s1, s2) = (stages(n, 2.0, 0.1), stages(n, 2.1, -0.2));
            let mut cached = Condensed::<3>::new(n, blocks, true, &QpSettings::default()).unwrap();
            // Same stages, another state and previous input: Hessian reused.
            cached.build(&data(&s1, [0.1, -0.05, 0.02], 0.01));
            let before = numbers(&cached);
            cached.build(&data(&s1, [-0.2, 0.1, -0.03], -0.02));
            let mut fresh = Condensed::<3>::new(n, blocks, true, &QpSettings::default()).unwrap();
            fresh.build(&data(&s1, [-0.2, 0.1, -0.03], -0.02));
            assert_eq!(numbers(&cached), numbers(&fresh));
            assert_ne!(
                numbers(&cached),
                before,
                "the state must change q and the bounds"
            );
            // One stage matrix changes: the Hessian and the lane rows follow.
            let mut s3 = s1.clone();
            s3[n / 2] = s2[n / 2];
            cached.build(&data(&s3, [-0.2, 0.1, -0.03], -0.02));
            let mut fresh = Condensed::<3>::new(n, blocks, true, &QpSettings::default()).unwrap();
            fresh.build(&data(&s3, [-0.2, 0.1, -0.03], -0.02));
            assert_eq!(numbers(&cached), numbers(&fresh));
            assert_ne!(cached.qp.p(), &{
                let mut f = Condensed::<3>::new(n, blocks, true, &QpSettings::default()).unwrap();
                f.build(&data(&s1, [0.0; 3], 0.0));
                f.qp.p().clone()
            });
        }
    }
}
