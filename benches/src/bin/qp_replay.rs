//! Replay a recorded sequence of condensed MPC QPs through the project's QP
//! layer ([`mpc_core::mpc::DenseQp`]: the warm-started dense dual active-set
//! solver, with the persistent `clarabel` solver as its fallback) and print
//! per-step times and agreement statistics as one JSON object on stdout;
//! `benches/python/qp_replay.py` turns them into medians and percentiles.
//!
//! Usage: `qp_replay FILE [REPEATS]`. FILE is the whitespace-separated text
//! written by `benches/python/qp_replay.py`:
//!
//! ```text
//! K N M
//! then K blocks of: P (N·N, row-major)  q (N)  A (M·N, row-major)  l (M)  u (M)  U_star (N)
//! ```
//!
//! Each QP is `min ½ Uᵀ P U + qᵀ U s.t. l ≤ A U ≤ u`. The time of one step
//! is `update` (copy P, q, l, u in) plus `solve`; per step the median over
//! REPEATS passes (default 5) of the whole sequence is kept. Two modes are
//! run: `active_set` (the default [`QpSettings`]) and `clarabel_only`
//! (`fast_path: false`: interior point on every step).
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]

use mpc_core::mpc::{DenseQp, QpSettings, QpSolver, QpStatus};
use nalgebra::DMatrix;
use std::time::Instant;

struct Qp {
    p: DMatrix<f64>,
    q: Vec<f64>,
    a: DMatrix<f64>,
    l: Vec<f64>,
    u: Vec<f64>,
    u_star: Vec<f64>,
}

fn read(path: &str) -> Result<(usize, usize, Vec<Qp>), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
    let mut it = text.split_ascii_whitespace();
    let mut next = || -> Result<f64, String> {
        it.next()
            .ok_or_else(|| "unexpected end of file".to_string())?
            .parse::<f64>()
            .map_err(|e| e.to_string())
    };
    let k = next()? as usize;
    let n = next()? as usize;
    let m = next()? as usize;
    let mut qps = Vec::with_capacity(k);
    for _ in 0..k {
        let mut take =
            |len: usize| -> Result<Vec<f64>, String> { (0..len).map(|_| next()).collect() };
        let p = DMatrix::from_row_slice(n, n, &take(n * n)?);
        let q = take(n)?;
        let a = DMatrix::from_row_slice(m, n, &take(m * n)?);
        let l = take(m)?;
        let u = take(m)?;
        let u_star = take(n)?;
        qps.push(Qp {
            p,
            q,
            a,
            l,
            u,
            u_star,
        });
    }
    Ok((n, m, qps))
}

/// What one mode of the replay measured: the per-step time (median over the
/// repeats, µs) and what the solver reported on the first pass.
struct Replay {
    per_step_us: Vec<f64>,
    unconstrained: Vec<bool>,
    clarabel: usize,
    n_failed: usize,
    max_err: f64,
    max_err_u0: f64,
}

fn run(n: usize, m: usize, qps: &[Qp], repeats: usize, fast: bool) -> Replay {
    let pattern = DMatrix::from_fn(m, n, |i, j| qps[0].a[(i, j)] != 0.0);
    let settings = QpSettings {
        fast_path: fast,
        ..QpSettings::default()
    };
    let mut solver =
        DenseQp::new(n, 0, Some(&pattern), m, &qps[0].l, &qps[0].u, &settings).unwrap();
    let mut times = vec![vec![0.0; repeats]; qps.len()];
    let mut out = Replay {
        per_step_us: Vec::with_capacity(qps.len()),
        unconstrained: vec![false; qps.len()],
        clarabel: 0,
        n_failed: 0,
        max_err: 0.0,
        max_err_u0: 0.0,
    };
    for r in 0..repeats {
        for (k, qp) in qps.iter().enumerate() {
            let t0 = Instant::now();
            solver
                .update(&qp.p, &qp.q, Some(&qp.a), &qp.l, &qp.u)
                .unwrap();
            let res = solver.solve();
            times[k][r] = t0.elapsed().as_secs_f64() * 1e6;
            if r > 0 {
                continue;
            }
            out.unconstrained[k] = res.status == QpStatus::Unconstrained;
            out.clarabel += usize::from(res.solver == QpSolver::Clarabel);
            if !res.status.is_usable() {
                out.n_failed += 1;
                continue;
            }
            for (x, y) in res.x.iter().zip(&qp.u_star) {
                out.max_err = out.max_err.max((x - y).abs());
            }
            out.max_err_u0 = out.max_err_u0.max((res.x[0] - qp.u_star[0]).abs());
        }
    }
    for t in &mut times {
        t.sort_by(|a, b| a.total_cmp(b));
        out.per_step_us.push(t[t.len() / 2]);
    }
    out
}

fn json(name: &str, r: &Replay) -> String {
    let list = |v: Vec<String>| v.join(", ");
    format!(
        "\"{name}\": {{\"per_step_us\": [{}], \"unconstrained\": [{}], \"n_clarabel\": {}, \"n_failed\": {}, \"max_abs_err_vs_U_star\": {:.3e}, \"max_abs_err_u0\": {:.3e}}}",
        list(r.per_step_us.iter().map(|t| format!("{t:.3}")).collect()),
        list(r.unconstrained.iter().map(|b| b.to_string()).collect()),
        r.clarabel,
        r.n_failed,
        r.max_err,
        r.max_err_u0
    )
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 2 {
        eprintln!("usage: qp_replay FILE [REPEATS]");
        std::process::exit(2);
    }
    let repeats = args
        .get(2)
        .and_then(|s| s.parse::<usize>().ok())
        .unwrap_or(5)
        .max(1);
    let (n, m, qps) = match read(&args[1]) {
        Ok(v) => v,
        Err(e) => {
            eprintln!("qp_replay: {e}");
            std::process::exit(1);
        }
    };
    let fast = run(n, m, &qps, repeats, true);
    let ip = run(n, m, &qps, repeats, false);
    println!(
        "{{\"N\": {n}, \"steps\": {}, \"repeats\": {repeats}, {}, {}}}",
        qps.len(),
        json("active_set", &fast),
        json("clarabel_only", &ip)
    );
}
