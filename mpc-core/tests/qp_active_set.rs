//! The dense dual active-set QP solver against independent truth: the KKT
//! conditions of a strictly convex QP (sufficient for optimality, checked with
//! the solver's own multipliers), `clarabel` (interior point, through
//! `DenseQp::solve_clarabel`), hand-solved small problems, and cold solves
//! (for the warm start). Recorded MPC QPs against the reference optimum of a
//! dense active-set solver are in `tests/qp_recorded.rs`.
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]

use mpc_core::mpc::qp::{
    ActiveSetSettings, ActiveSetStatus, DenseQp, DualActiveSet, QpSettings, QpSolver, QpStatus,
    Side,
};
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;
use std::time::Instant;

/// Small deterministic generator (no extra crates).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64) / ((1u64 << 53) as f64)
    }
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next()
    }
    fn below(&mut self, k: usize) -> usize {
        ((self.next() * k as f64) as usize).min(k - 1)
    }
}

#[derive(Clone, Debug)]
struct Qp {
    p: DMatrix<f64>,
    q: Vec<f64>,
    a: DMatrix<f64>,
    l: Vec<f64>,
    u: Vec<f64>,
}

impl Qp {
    fn n(&self) -> usize {
        self.q.len()
    }
    fn m(&self) -> usize {
        self.l.len()
    }
    fn pattern(&self) -> DMatrix<bool> {
        DMatrix::from_fn(self.m(), self.n(), |i, j| self.a[(i, j)] != 0.0)
    }
    fn objective(&self, z: &[f64]) -> f64 {
        let zv = DVector::from_column_slice(z);
        0.5 * zv.dot(&(&self.p * &zv)) + DVector::from_column_slice(&self.q).dot(&zv)
    }
}

/// A random feasible strictly convex QP: `P = GᵀG + δI` (δ ≥ 0.1), rows of
/// four kinds (box, rate-like pairs, dense, equality), some duplicated and
/// some with one bound absent, bounds placed around a random feasible point.
fn random_qp(rng: &mut Lcg, n: usize, m: usize, scale: f64) -> Qp {
    let g = DMatrix::from_fn(n, n, |_, _| rng.range(-1.0, 1.0));
    let delta = rng.range(0.1, 1.0);
    let p = g.transpose() * &g + DMatrix::identity(n, n) * delta;
    let p = (&p + p.transpose()) * 0.5;
    let q: Vec<f64> = (0..n).map(|_| scale * rng.range(-1.0, 1.0)).collect();
    let zf: Vec<f64> = (0..n).map(|_| rng.range(-1.0, 1.0)).collect();
    let mut a = DMatrix::zeros(m, n);
    let mut l = vec![f64::NEG_INFINITY; m];
    let mut u = vec![f64::INFINITY; m];
    let mut n_eq = 0;
    for i in 0..m {
        let kind = rng.below(10);
        if kind == 9 && i > 0 {
            // duplicate of an earlier row (degenerate: not linearly independent)
            let r = rng.below(i);
            for j in 0..n {
                a[(i, j)] = a[(r, j)];
            }
            l[i] = l[r];
            u[i] = u[r];
            continue;
        }
        match kind {
            0..=3 => a[(i, rng.below(n))] = rng.range(0.5, 2.0),
            4..=5 => {
                let j = rng.below(n);
                let k = (j + 1) % n;
                a[(i, j)] = 1.0;
                if k != j {
                    a[(i, k)] = -1.0;
                }
            }
            _ => {
                for j in 0..n {
                    a[(i, j)] = rng.range(-1.0, 1.0);
                }
            }
        }
        let az: f64 = (0..n).map(|j| a[(i, j)] * zf[j]).sum();
        if kind == 8 && n_eq < n / 3 {
            n_eq += 1;
            l[i] = az;
            u[i] = az;
            continue;
        }
        let side = rng.below(4);
        if side != 0 {
            u[i] = az + rng.range(0.0, 0.5);
        }
        if side != 1 {
            l[i] = az - rng.range(0.0, 0.5);
        }
    }
    Qp { p, q, a, l, u }
}

/// KKT residuals of `(z, y)`: (primal violation, stationarity, sign/complementarity violation).
fn kkt(qp: &Qp, z: &[f64], y: &[f64]) -> (f64, f64, f64) {
    let (n, m) = (qp.n(), qp.m());
    let mut primal: f64 = 0.0;
    let mut compl: f64 = 0.0;
    let mut grad: Vec<f64> = (0..n)
        .map(|i| (0..n).map(|j| qp.p[(i, j)] * z[j]).sum::<f64>() + qp.q[i])
        .collect();
    for i in 0..m {
        let az: f64 = (0..n).map(|j| qp.a[(i, j)] * z[j]).sum();
        primal = primal.max(az - qp.u[i]).max(qp.l[i] - az);
        for j in 0..n {
            grad[j] += qp.a[(i, j)] * y[i];
        }
        // y_i > 0 only at the upper bound, y_i < 0 only at the lower bound.
        if y[i] > 0.0 {
            compl = compl.max(y[i] * (qp.u[i] - az).abs().min(1.0));
            if !qp.u[i].is_finite() {
                compl = compl.max(y[i]);
            }
        } else if y[i] < 0.0 {
            compl = compl.max(-y[i] * (az - qp.l[i]).abs().min(1.0));
            if !qp.l[i].is_finite() {
                compl = compl.max(-y[i]);
            }
        }
    }
    let stat = grad.iter().fold(0.0f64, |s, g| s.max(g.abs()));
    (primal, stat, compl)
}

fn solver_for(qp: &Qp, s: ActiveSetSettings) -> DualActiveSet {
    let has_l: Vec<bool> = qp.l.iter().map(|v| v.is_finite()).collect();
    let has_u: Vec<bool> = qp.u.iter().map(|v| v.is_finite()).collect();
    DualActiveSet::new(qp.n(), qp.m(), Some(&qp.pattern()), &has_l, &has_u, s).unwrap()
}

fn solve_as(solver: &mut DualActiveSet, qp: &Qp) -> (ActiveSetStatus, Vec<f64>, Vec<f64>) {
    let st = solver
        .solve(&qp.p, &qp.q, &qp.a, &qp.l, &qp.u, None)
        .unwrap();
    let mut y = vec![0.0; qp.m()];
    solver.duals(&mut y);
    (st, solver.solution().to_vec(), y)
}

fn clarabel(qp: &Qp) -> (QpStatus, Vec<f64>) {
    let mut d = DenseQp::new(
        qp.n(),
        0,
        Some(&qp.pattern()),
        qp.m(),
        &qp.l,
        &qp.u,
        &QpSettings::default(),
    )
    .unwrap();
    d.update(&qp.p, &qp.q, Some(&qp.a), &qp.l, &qp.u).unwrap();
    let r = d.solve_clarabel();
    (r.status, r.x.to_vec())
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).fold(0.0, |s, (x, y)| s.max((x - y).abs()))
}

/// The KKT point of the active-set solver: feasible, stationary, signs and
/// complementarity right, with its own multipliers.
fn assert_kkt(qp: &Qp, z: &[f64], y: &[f64], tag: &str) {
    let (pr, st, co) = kkt(qp, z, y);
    let ymax = y.iter().fold(1.0f64, |s, v| s.max(v.abs()));
    assert!(pr <= 1e-9, "{tag}: primal violation {pr:e}");
    assert!(st <= 1e-9 * ymax.max(1.0), "{tag}: stationarity {st:e}");
    assert!(co <= 1e-9 * ymax, "{tag}: complementarity {co:e}");
}

#[test]
fn random_qps_satisfy_kkt_and_match_clarabel() {
    let mut rng = Lcg(2024);
    let mut n_active = 0;
    for trial in 0..120 {
        let n = [2, 3, 5, 8, 13, 20, 30, 45][trial % 8];
        let m = [1, n / 2 + 1, n, 2 * n, 3 * n][trial % 5];
        let scale = [0.3, 3.0, 30.0][trial % 3];
        let qp = random_qp(&mut rng, n, m, scale);
        let mut s = solver_for(&qp, ActiveSetSettings::default());
        let (st, z, y) = solve_as(&mut s, &qp);
        let tag = format!("trial {trial} n={n} m={m}");
        assert_eq!(st, ActiveSetStatus::Optimal, "{tag}");
        assert_kkt(&qp, &z, &y, &tag);
        if s.active_len() > 0 {
            n_active += 1;
        }
        let (cst, zc) = clarabel(&qp);
        assert_eq!(cst, QpStatus::Solved, "{tag}: clarabel");
        let f = qp.objective(&z);
        let fc = qp.objective(&zc);
        // Same optimum: z is the exact KKT point, clarabel's objective can
        // only be above it (up to its feasibility tolerance).
        assert!(
            (f - fc).abs() <= 1e-6 * (1.0 + f.abs()),
            "{tag}: objective {f} vs clarabel {fc}"
        );
        assert!(max_diff(&z, &zc) < 1e-4, "{tag}: z vs clarabel");
    }
    assert!(n_active >= 90, "only {n_active} problems had active rows");
}

#[test]
fn warm_start_gives_the_cold_answer_on_a_drifting_sequence() {
    // MPC-like sequence: fixed structure, P fixed for stretches then
    // changing, q and bounds drifting; every warm solve must equal a cold
    // solve of the same problem.
    let mut rng = Lcg(99);
    let base = random_qp(&mut rng, 20, 40, 5.0);
    let mut warm = solver_for(&base, ActiveSetSettings::default());
    let mut qp = base.clone();
    let mut reused = 0;
    for k in 0..200 {
        for v in qp.q.iter_mut() {
            *v += 0.3 * rng.range(-1.0, 1.0);
        }
        if k % 25 == 24 {
            let g = DMatrix::from_fn(20, 20, |_, _| 0.05 * rng.range(-1.0, 1.0));
            qp.p = &base.p + g.transpose() * g;
        }
        if k % 40 == 39 {
            // change a dense row's coefficients (cached M row invalid)
            for j in 0..20 {
                if qp.a[(5, j)] != 0.0 {
                    qp.a[(5, j)] *= 1.1;
                }
            }
        }
        let before = warm.factorizations();
        let (st, z, y) = solve_as(&mut warm, &qp);
        if warm.factorizations() == before {
            reused += 1;
        }
        assert_eq!(st, ActiveSetStatus::Optimal, "step {k}");
        assert_kkt(&qp, &z, &y, &format!("step {k}"));
        let mut cold = solver_for(&qp, ActiveSetSettings::default());
        let (st_c, zc, _) = solve_as(&mut cold, &qp);
        assert_eq!(st_c, ActiveSetStatus::Optimal);
        assert!(max_diff(&z, &zc) < 1e-9, "step {k}: warm vs cold");
    }
    // P changed 8 times: the factor was reused on the other steps.
    assert_eq!(reused, 200 - 8 - 1);
}

#[test]
fn hand_solved_degenerate_vertex() {
    // min ½‖z − (2, 1.5)‖²  s.t. z1 ≤ 1, z2 ≤ 1, z1 + z2 ≤ 2, and z1 ≤ 1
    // again: four rows hold with equality at the optimum (1, 1), only two
    // are independent. KKT by hand: z2 − 1.5 + y2 = 0 → y2 = 0.5; z1 − 2 +
    // y0 + y3 + y2 = 0 → y0 + y3 = 0.5; y1 = 0.
    let qp = Qp {
        p: DMatrix::identity(2, 2),
        q: vec![-2.0, -1.5],
        a: DMatrix::from_row_slice(4, 2, &[1.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 0.0]),
        l: vec![f64::NEG_INFINITY; 4],
        u: vec![1.0, 1.0, 2.0, 1.0],
    };
    let mut s = solver_for(&qp, ActiveSetSettings::default());
    let (st, z, y) = solve_as(&mut s, &qp);
    assert_eq!(st, ActiveSetStatus::Optimal);
    assert!(max_diff(&z, &[1.0, 1.0]) < 1e-14, "{z:?}");
    assert_kkt(&qp, &z, &y, "vertex");
    assert!((y[2] - 0.5).abs() < 1e-14 && (y[0] + y[3] - 0.5).abs() < 1e-14 && y[1] == 0.0);
}

#[test]
fn hand_solved_singular_addition() {
    // min ½‖z − (2, 2)‖² s.t. z1 ≤ 1, z2 ≤ 1, 0.1 (z1 + z2) ≤ 0.15. The
    // solver adds z1 ≤ 1 and z2 ≤ 1 first (larger violations), then the
    // third row, which is in their span (singular Gram update): the step
    // along the null direction must free both boxes. Optimum by symmetry:
    // z = (0.75, 0.75), only the third row active, y = 12.5.
    let qp = Qp {
        p: DMatrix::identity(2, 2),
        q: vec![-2.0, -2.0],
        a: DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 1.0, 0.1, 0.1]),
        l: vec![f64::NEG_INFINITY; 3],
        u: vec![1.0, 1.0, 0.15],
    };
    let mut s = solver_for(&qp, ActiveSetSettings::default());
    let (st, z, y) = solve_as(&mut s, &qp);
    assert_eq!(st, ActiveSetStatus::Optimal);
    assert!(max_diff(&z, &[0.75, 0.75]) < 1e-13, "{z:?}");
    assert!(max_diff(&y, &[0.0, 0.0, 12.5]) < 1e-11, "{y:?}");
    assert_eq!(s.active_set().collect::<Vec<_>>(), vec![(2, Side::Upper)]);
    assert!(s.iterations() >= 4, "{} iterations", s.iterations());
}

#[test]
fn hand_solved_equality_and_two_sided_rows() {
    // min ½(z1² + z2² + z3²) − z1 s.t. z1 + z2 + z3 = 3, −0.5 ≤ z2 − z3 ≤ 0.5,
    // 0 ≤ z1 ≤ 1.2. Without the box: z = (5/3, 2/3, 2/3); the box caps z1 at
    // 1.2, the rest shares 1.8 equally: z = (1.2, 0.9, 0.9).
    let inf = f64::INFINITY;
    let qp = Qp {
        p: DMatrix::identity(3, 3),
        q: vec![-1.0, 0.0, 0.0],
        a: DMatrix::from_row_slice(3, 3, &[1.0, 1.0, 1.0, 0.0, 1.0, -1.0, 1.0, 0.0, 0.0]),
        l: vec![3.0, -0.5, 0.0],
        u: vec![3.0, 0.5, 1.2],
    };
    let mut s = solver_for(&qp, ActiveSetSettings::default());
    let (st, z, y) = solve_as(&mut s, &qp);
    assert_eq!(st, ActiveSetStatus::Optimal);
    assert!(max_diff(&z, &[1.2, 0.9, 0.9]) < 1e-14, "{z:?}");
    assert_kkt(&qp, &z, &y, "eq");
    // y_eq = −0.9 (from z2 + y_eq = 0), y_box = 1 − 1.2 + 0.9 ... = −(z1 − 1 + y_eq) = 0.7.
    assert!(
        (y[0] + 0.9).abs() < 1e-14 && (y[2] - 0.7).abs() < 1e-14,
        "{y:?}"
    );
    let _ = inf;
}

#[test]
fn infeasible_and_nonconvex_are_statuses() {
    let inf = f64::INFINITY;
    // z ≤ 0 and z ≥ 1 in two rows: infeasible.
    let qp = Qp {
        p: DMatrix::identity(1, 1),
        q: vec![0.0],
        a: DMatrix::from_row_slice(2, 1, &[1.0, 2.0]),
        l: vec![-inf, 2.0],
        u: vec![0.0, inf],
    };
    let mut s = solver_for(&qp, ActiveSetSettings::default());
    assert_eq!(solve_as(&mut s, &qp).0, ActiveSetStatus::Infeasible);
    // l > u
    let mut bad = qp.clone();
    bad.l = vec![1.0, 2.0];
    bad.u = vec![0.0, 3.0];
    let mut s = solver_for(&bad, ActiveSetSettings::default());
    assert_eq!(solve_as(&mut s, &bad).0, ActiveSetStatus::Infeasible);
    // Indefinite P.
    let mut nc = qp.clone();
    nc.p[(0, 0)] = -1.0;
    nc.l = vec![-inf, -1.0];
    let mut s = solver_for(&nc, ActiveSetSettings::default());
    assert_eq!(solve_as(&mut s, &nc).0, ActiveSetStatus::NotConvex);
    // Non-finite q.
    let mut nf = nc.clone();
    nf.p[(0, 0)] = 1.0;
    nf.q[0] = f64::NAN;
    let mut s = solver_for(&nf, ActiveSetSettings::default());
    assert_eq!(solve_as(&mut s, &nf).0, ActiveSetStatus::NonFinite);
    // A deadline already passed (feasible problem).
    let mut ok = qp.clone();
    ok.l = vec![-inf, -1.0];
    let mut s = solver_for(&ok, ActiveSetSettings::default());
    let st = s
        .solve(&ok.p, &ok.q, &ok.a, &ok.l, &ok.u, Some(Instant::now()))
        .unwrap();
    assert_eq!(st, ActiveSetStatus::MaxTime);
    // Wrong sizes are errors.
    assert!(s
        .solve(&qp.p, &[0.0, 0.0], &qp.a, &qp.l, &qp.u, None)
        .is_err());
}

#[test]
fn dense_qp_falls_back_to_clarabel() {
    // Positive semidefinite P (an LP direction): the active set reports
    // NotConvex, clarabel solves it. min ½ z1² − z2, 0 ≤ z2 ≤ 1, −1 ≤ z1 ≤ 1.
    let qp = Qp {
        p: DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 0.0]),
        q: vec![0.5, -1.0],
        a: DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 1.0]),
        l: vec![-1.0, 0.0],
        u: vec![1.0, 1.0],
    };
    let mut d = DenseQp::new(
        2,
        0,
        Some(&qp.pattern()),
        2,
        &qp.l,
        &qp.u,
        &QpSettings::default(),
    )
    .unwrap();
    d.update(&qp.p, &qp.q, Some(&qp.a), &qp.l, &qp.u).unwrap();
    let r = d.solve();
    assert_eq!((r.status, r.solver), (QpStatus::Solved, QpSolver::Clarabel));
    assert!(max_diff(r.x, &[-0.5, 1.0]) < 1e-6, "{:?}", r.x);
    assert_eq!(d.last_active_set_status(), Some(ActiveSetStatus::NotConvex));
    // Iteration limit 1 on a problem that needs more: clarabel answers, same optimum.
    let mut rng = Lcg(5);
    let qp = random_qp(&mut rng, 10, 30, 30.0);
    let settings = QpSettings {
        active_set: ActiveSetSettings {
            max_iter: 1,
            ..ActiveSetSettings::default()
        },
        ..QpSettings::default()
    };
    let mut d = DenseQp::new(10, 0, Some(&qp.pattern()), 30, &qp.l, &qp.u, &settings).unwrap();
    d.update(&qp.p, &qp.q, Some(&qp.a), &qp.l, &qp.u).unwrap();
    let r = d.solve();
    assert_eq!((r.status, r.solver), (QpStatus::Solved, QpSolver::Clarabel));
    let zc = r.x.to_vec();
    let mut s = solver_for(&qp, ActiveSetSettings::default());
    let (st, z, _) = solve_as(&mut s, &qp);
    assert_eq!(st, ActiveSetStatus::Optimal);
    assert!(s.iterations() > 1);
    assert!(max_diff(&z, &zc) < 1e-5);
    // A zero time budget: MaxTime, never a panic, and no clarabel run.
    let settings = QpSettings {
        time_limit_s: 1e-300,
        ..QpSettings::default()
    };
    let mut d = DenseQp::new(10, 0, Some(&qp.pattern()), 30, &qp.l, &qp.u, &settings).unwrap();
    d.update(&qp.p, &qp.q, Some(&qp.a), &qp.l, &qp.u).unwrap();
    assert_eq!(d.solve().status, QpStatus::MaxTime);
}

fn qp_strategy() -> impl Strategy<Value = (u64, usize, usize, f64)> {
    (
        any::<u64>(),
        1usize..=24,
        0usize..=60,
        prop_oneof![Just(0.1), Just(1.0), Just(10.0), Just(100.0)],
    )
}

proptest! {
    // 256 cases by default; PROPTEST_CASES overrides (run once with 100000).
    #![proptest_config(ProptestConfig::default())]

    /// Any feasible strictly convex QP of the generator's family: the
    /// active-set solver ends at a KKT point, cold and warm.
    #[test]
    fn active_set_reaches_kkt((seed, n, m, scale) in qp_strategy()) {
        let mut rng = Lcg(seed);
        let qp = random_qp(&mut rng, n, m, scale);
        let mut s = solver_for(&qp, ActiveSetSettings::default());
        let (st, z, y) = solve_as(&mut s, &qp);
        prop_assert_eq!(st, ActiveSetStatus::Optimal);
        assert_kkt(&qp, &z, &y, "cold");
        // Warm: perturb q, solve again, then return to the first problem.
        let mut qp2 = qp.clone();
        for v in qp2.q.iter_mut() {
            *v = -*v + rng.range(-1.0, 1.0);
        }
        let (st2, z2, y2) = solve_as(&mut s, &qp2);
        prop_assert_eq!(st2, ActiveSetStatus::Optimal);
        assert_kkt(&qp2, &z2, &y2, "warm");
        let (st3, z3, _) = solve_as(&mut s, &qp);
        prop_assert_eq!(st3, ActiveSetStatus::Optimal);
        prop_assert!(max_diff(&z, &z3) < 1e-9);
    }
}
