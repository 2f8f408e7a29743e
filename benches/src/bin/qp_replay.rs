//! Replay a recorded sequence of condensed MPC QPs through the project's QP
//! layer ([`mpc_core::mpc::DenseQp`]: exact unconstrained fast path, else the
//! persistent `clarabel` solver updated in place) and print timing and
//! agreement statistics as one JSON object on stdout.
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
//! run: `fast` (fast path, clarabel when a constraint is active) and
//! `clarabel` (interior point on every step).
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]

use mpc_core::mpc::{DenseQp, QpSettings, QpStatus};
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

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let idx = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[idx]
}

struct Stats {
    median_us: f64,
    p90_us: f64,
    median_unc_us: f64,
    median_ip_us: f64,
    n_unconstrained: usize,
    n_ip: usize,
    n_failed: usize,
    max_err: f64,
    max_err_u0: f64,
    mean_iters: f64,
}

fn run(n: usize, m: usize, qps: &[Qp], repeats: usize, fast: bool) -> Stats {
    let pattern = DMatrix::from_fn(m, n, |i, j| qps[0].a[(i, j)] != 0.0);
    let settings = QpSettings {
        fast_path: fast,
        ..QpSettings::default()
    };
    let mut solver =
        DenseQp::new(n, 0, Some(&pattern), m, &qps[0].l, &qps[0].u, &settings).unwrap();
    let mut times = vec![vec![0.0; repeats]; qps.len()];
    let mut statuses = vec![QpStatus::Failed; qps.len()];
    let mut iters = vec![0u32; qps.len()];
    let mut max_err: f64 = 0.0;
    let mut max_err_u0: f64 = 0.0;
    for r in 0..repeats {
        for (k, qp) in qps.iter().enumerate() {
            let t0 = Instant::now();
            solver
                .update(&qp.p, &qp.q, Some(&qp.a), &qp.l, &qp.u)
                .unwrap();
            let res = solver.solve();
            let dt = t0.elapsed().as_secs_f64();
            times[k][r] = dt * 1e6;
            if r == 0 {
                statuses[k] = res.status;
                iters[k] = res.iterations;
                if res.status.is_usable() {
                    for (x, y) in res.x.iter().zip(&qp.u_star) {
                        max_err = max_err.max((x - y).abs());
                    }
                    max_err_u0 = max_err_u0.max((res.x[0] - qp.u_star[0]).abs());
                }
            }
        }
    }
    let per_step: Vec<f64> = times
        .iter_mut()
        .map(|t| {
            t.sort_by(|a, b| a.total_cmp(b));
            t[t.len() / 2]
        })
        .collect();
    let mut all = per_step.clone();
    all.sort_by(|a, b| a.total_cmp(b));
    let mut unc: Vec<f64> = per_step
        .iter()
        .zip(&statuses)
        .filter(|(_, s)| **s == QpStatus::Unconstrained)
        .map(|(t, _)| *t)
        .collect();
    unc.sort_by(|a, b| a.total_cmp(b));
    let mut ip: Vec<f64> = per_step
        .iter()
        .zip(&statuses)
        .filter(|(_, s)| **s != QpStatus::Unconstrained)
        .map(|(t, _)| *t)
        .collect();
    ip.sort_by(|a, b| a.total_cmp(b));
    let n_ip = ip.len();
    let ip_iters: Vec<u32> = iters
        .iter()
        .zip(&statuses)
        .filter(|(_, s)| **s != QpStatus::Unconstrained)
        .map(|(i, _)| *i)
        .collect();
    Stats {
        median_us: percentile(&all, 0.5),
        p90_us: percentile(&all, 0.9),
        median_unc_us: percentile(&unc, 0.5),
        median_ip_us: percentile(&ip, 0.5),
        n_unconstrained: unc.len(),
        n_ip,
        n_failed: statuses.iter().filter(|s| !s.is_usable()).count(),
        max_err,
        max_err_u0,
        mean_iters: if ip_iters.is_empty() {
            0.0
        } else {
            ip_iters.iter().map(|&i| i as f64).sum::<f64>() / ip_iters.len() as f64
        },
    }
}

fn json(name: &str, s: &Stats) -> String {
    let f = |v: f64| {
        if v.is_finite() {
            format!("{v:.3}")
        } else {
            "null".to_string()
        }
    };
    format!(
        "\"{name}\": {{\"median_us\": {}, \"p90_us\": {}, \"median_unconstrained_us\": {}, \"median_interior_point_us\": {}, \"n_unconstrained\": {}, \"n_interior_point\": {}, \"n_failed\": {}, \"mean_ip_iterations\": {}, \"max_abs_err_vs_U_star\": {:.3e}, \"max_abs_err_u0\": {:.3e}}}",
        f(s.median_us),
        f(s.p90_us),
        f(s.median_unc_us),
        f(s.median_ip_us),
        s.n_unconstrained,
        s.n_ip,
        s.n_failed,
        f(s.mean_iters),
        s.max_err,
        s.max_err_u0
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
        json("fast_path_then_clarabel", &fast),
        json("clarabel_only", &ip)
    );
}
