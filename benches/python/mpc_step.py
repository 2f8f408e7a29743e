"""MPC step: lanempc's Mpc.step against OSQP and cvxpy on the same QP sequence.

A closed-loop lane change (0.5 m to the left at 3 m/s, f1tenth car; a
gentle one over 6 m and a sharp one over 1.5 m with a 0.3 rad/s steering-rate
limit, so that constraints become active) is driven
in a plain Python loop: lanempc's Mpc steers lanempc's SingleTrack plant
(RK4, 20 ms, first-order steering servo). Every step's condensed QP
(``Mpc.last_qp()``: min 1/2 z'Pz + q'z s.t. l <= Az <= u) is recorded. Then:

* lanempc: ``Mpc.step`` wall time seen from Python (projection on the path,
  delay compensation, linearisation + exact discretisation of every stage,
  terminal Riccati cost, condensing, unconstrained fast path or clarabel,
  diagnostics, plus the Python call); the loop is run ``--repeats`` times
  (it is deterministic, so the QPs are identical) and per step the median
  is kept; ``solve_time_s`` is the same step timed inside Rust.
* OSQP 1.x: one persistent problem (upper-triangular P, fixed A pattern),
  each step ``update(Px, q, Ax, l, u)`` + ``solve()`` warm-started from the
  previous solution; eps_abs = eps_rel = 1e-6, polishing off.
* cvxpy: a parametrised (DPP) problem built once, 1/2 ||L'z||^2 + q'z with
  L the Cholesky factor of P as a parameter, A, l, u parameters; each step
  sets the parameter values and calls ``solve(warm_start=True)`` with
  cvxpy's default QP solver (printed).

OSQP and cvxpy time only the QP (they get the matrices lanempc built), so the
ratios understate lanempc's advantage. Prints medians (µs), ratios and the
largest difference between the solvers' solutions and lanempc's.

With ``--json-out FILE`` (``make bench-json``) the same two lane changes
are driven with horizon N = 30 (the testbed's MPC) and the bench.json
fragment ``{"mpc": ...}`` is written: the whole step's p50 and p99 over
every step of both (``n30_p50_us``, ``n30_p99_us``, timed inside Rust), and
over the steps whose QP has an active constraint the median of lanempc's
whole step and of OSQP's update+solve on the same QP
(``constrained_median_us``, ``osqp_constrained_median_us``), with the
largest difference of the first input between the two.

Run from the repository root:
python benches/python/mpc_step.py [--repeats R] [--horizon N] [--json-out FILE]
"""

import argparse
import json
import math
import time
from pathlib import Path as FsPath

import cvxpy as cp
import numpy as np
import osqp
import scipy.sparse as sp

import lanempc
from lanempc.mpc import Mpc, MpcConfig
from lanempc.vehicle import Path, SingleTrack, VehicleParams, VehicleState

DT = 0.02
V = 3.0


def lane_change_path(length):
    """0.5 m to the left between x = 10 m and x = 10 m + length (cosine blend)."""
    x = np.arange(0.0, 60.0, 0.1)
    y = np.where(x < 10.0, 0.0, np.where(x > 10.0 + length, 0.5,
                 0.25 * (1 - np.cos(np.pi * (x - 10.0) / length))))
    return Path(np.stack([x, y], axis=1))


def drive(steps, record, steer_rate_max, length, horizon=None):
    params = VehicleParams.f1tenth()
    extra = {} if horizon is None else {"horizon": horizon}
    mpc = Mpc(params, MpcConfig(time_budget_s=math.inf, v_ref=V, steer_rate_max=steer_rate_max, **extra))
    plant = SingleTrack(params)
    path = lane_change_path(length)
    x = np.array([0.0, 0.0, 0.0, V, 0.0, 0.0, 0.0])
    wall, rust, qps, status, ey = [], [], [], [], []
    for _ in range(steps):
        s = VehicleState.from_single_track(x)
        t0 = time.perf_counter()
        cmd, diag = mpc.step(s, path, DT)
        wall.append(time.perf_counter() - t0)
        rust.append(diag.solve_time_s)
        status.append(diag.status)
        ey.append(diag.e_y)
        if record:
            qps.append({k: np.array(v) for k, v in mpc.last_qp().items()})
        rate = (cmd.steer - x[2]) / 0.05
        x = plant.step(x, [rate, cmd.accel], DT)
    return np.array(wall), np.array(rust), qps, status, np.array(ey)


def osqp_replay(qps, repeats):
    n = qps[0]["q"].size
    iu = np.triu_indices(n)
    p_csc = sp.csc_matrix((np.ones(len(iu[0])), iu), shape=(n, n))
    p_csc.sort_indices()
    pr, pc = [], []
    for j in range(n):
        for k in range(p_csc.indptr[j], p_csc.indptr[j + 1]):
            pr.append(p_csc.indices[k])
            pc.append(j)
    pr, pc = np.array(pr), np.array(pc)
    mask = np.zeros_like(qps[0]["A"], dtype=bool)
    for qp in qps:
        mask |= qp["A"] != 0
    ar, ac = np.nonzero(mask)
    a_csc = sp.csc_matrix((np.ones(len(ar)), (ar, ac)), shape=mask.shape)
    a_csc.sort_indices()
    ai, aj = [], []
    for j in range(a_csc.shape[1]):
        for k in range(a_csc.indptr[j], a_csc.indptr[j + 1]):
            ai.append(a_csc.indices[k])
            aj.append(j)
    ai, aj = np.array(ai), np.array(aj)
    q0 = qps[0]
    p_csc.data[:] = q0["P"][pr, pc]
    a_csc.data[:] = q0["A"][ai, aj]
    solver = osqp.OSQP()
    solver.setup(P=p_csc, q=q0["q"], A=a_csc, l=q0["l"], u=q0["u"], eps_abs=1e-6, eps_rel=1e-6,
                 polishing=False, warm_starting=True, verbose=False)
    times = np.zeros((len(qps), repeats))
    xs = []
    for r in range(repeats):
        for i, qp in enumerate(qps):
            px, ax = qp["P"][pr, pc], qp["A"][ai, aj]
            t0 = time.perf_counter()
            solver.update(Px=px, q=qp["q"], Ax=ax, l=qp["l"], u=qp["u"])
            res = solver.solve()
            times[i, r] = time.perf_counter() - t0
            if r == 0:
                xs.append(np.array(res.x))
    return np.median(times, axis=1), xs


def cvxpy_replay(qps, repeats):
    n = qps[0]["q"].size
    rows_u = np.isfinite(qps[0]["u"])
    rows_l = np.isfinite(qps[0]["l"])
    z = cp.Variable(n)
    lt = cp.Parameter((n, n))
    q = cp.Parameter(n)
    a = cp.Parameter(qps[0]["A"].shape)
    lo = cp.Parameter(int(rows_l.sum()))
    up = cp.Parameter(int(rows_u.sum()))
    cons = [(a @ z)[np.nonzero(rows_u)[0]] <= up, (a @ z)[np.nonzero(rows_l)[0]] >= lo]
    prob = cp.Problem(cp.Minimize(0.5 * cp.sum_squares(lt @ z) + q @ z), cons)
    assert prob.is_dpp()
    times = np.zeros((len(qps), repeats))
    xs = []
    for r in range(repeats):
        for i, qp in enumerate(qps):
            t0 = time.perf_counter()
            lt.value = np.linalg.cholesky(qp["P"]).T
            q.value = qp["q"]
            a.value = qp["A"]
            lo.value = qp["l"][rows_l]
            up.value = qp["u"][rows_u]
            prob.solve(warm_start=True)
            times[i, r] = time.perf_counter() - t0
            if r == 0:
                xs.append(np.array(z.value))
    return np.median(times, axis=1), xs, prob.solver_stats.solver_name


def scenario(args, steer_rate_max, length, label):
    wall, rust, qps, status, ey = drive(args.steps, True, steer_rate_max, length, args.horizon)
    walls, rusts = [wall], [rust]
    for _ in range(args.repeats - 1):
        w, r, _, _, _ = drive(args.steps, False, steer_rate_max, length, args.horizon)
        walls.append(w)
        rusts.append(r)
    lm_wall = np.median(np.stack(walls, axis=1), axis=1)
    lm_rust = np.median(np.stack(rusts, axis=1), axis=1)
    o_t, o_x = osqp_replay(qps, args.repeats)
    c_t, c_x, c_name = cvxpy_replay(qps, args.repeats)
    ref = [qp["x"] for qp in qps]
    d_osqp = max(float(np.max(np.abs(a - b))) for a, b in zip(o_x, ref))
    d_cvx = max(float(np.max(np.abs(a - b))) for a, b in zip(c_x, ref))
    counts = {s: status.count(s) for s in sorted(set(status))}
    n = qps[0]["q"].size
    m = qps[0]["A"].shape[0]
    print(f"\n[{label}] {args.steps} steps of {DT} s at {V} m/s, QP n={n} m={m}, "
          f"statuses {counts}, max |e_y| {np.max(np.abs(ey)):.3f} m, cvxpy solver {c_name}")
    med = lambda a: float(np.median(a)) * 1e6  # noqa: E731
    p90 = lambda a: float(np.percentile(a, 90)) * 1e6  # noqa: E731
    rows = [
        ("lanempc Mpc.step (Python call)", lm_wall),
        ("lanempc step inside Rust", lm_rust),
        ("OSQP update+solve (QP only)", o_t),
        ("cvxpy param+solve (QP only)", c_t),
    ]
    print(f"{'':34s} {'median us':>10s} {'p90 us':>10s} {'median / lanempc':>17s}")
    base = med(lm_wall)
    for name, t in rows:
        print(f"{name:34s} {med(t):10.1f} {p90(t):10.1f} {med(t) / base:17.2f}")
    hard = np.array([st not in ("unconstrained", "not_applicable") for st in status])
    if hard.any():
        print(f"  only the {int(hard.sum())} steps with an active constraint (median us): "
              + ", ".join(f"{name.split(' (')[0]} {med(t[hard]):.1f}" for name, t in rows))
    print(f"max |z_osqp - z_lanempc| = {d_osqp:.2e}, max |z_cvxpy - z_lanempc| = {d_cvx:.2e}")
    first = max(abs(float(a[0]) - float(b[0])) for a, b in zip(o_x, ref))
    return {"rust": lm_rust, "osqp": o_t, "hard": hard, "first_input_diff": first}


def json_fragment(results, horizon):
    """bench.json's ``mpc`` key from the scenarios' per-step times (s)."""
    rust = np.concatenate([r["rust"] for r in results])
    hard = np.concatenate([r["hard"] for r in results])
    osqp_t = np.concatenate([r["osqp"] for r in results])
    us = lambda a, q: round(float(np.percentile(a, q)) * 1e6, 2)  # noqa: E731
    out = {
        f"n{horizon}_p50_us": us(rust, 50),
        f"n{horizon}_p99_us": us(rust, 99),
        "steps": int(rust.size),
        "constrained_steps": int(hard.sum()),
        "first_input_max_diff_vs_osqp": max(r["first_input_diff"] for r in results),
        "timed": "Mpc.step inside Rust (Diagnostics.solve_time_s); OSQP update+solve of the same QP",
    }
    if hard.any():
        out["constrained_median_us"] = us(rust[hard], 50)
        out["osqp_constrained_median_us"] = us(osqp_t[hard], 50)
    return {"mpc": out}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--horizon", type=int, default=None,
                    help="MPC horizon N (default: MpcConfig's; 30 with --json-out)")
    ap.add_argument("--json-out", type=FsPath, help="write the bench.json fragment {'mpc': ...} here")
    args = ap.parse_args()
    if args.json_out and args.horizon is None:
        args.horizon = 30
    print(f"lanempc {lanempc.__version__}, osqp {osqp.__version__}, cvxpy {cp.__version__}; repeats {args.repeats}"
          + (f", horizon {args.horizon}" if args.horizon else ""))
    results = [
        scenario(args, None, 6.0, "lane change over 6 m, f1tenth limits (3.2 rad/s)"),
        scenario(args, 0.3, 1.5, "lane change over 1.5 m, steering rate limit 0.3 rad/s"),
    ]
    if args.json_out:
        horizon = args.horizon or MpcConfig().horizon
        args.json_out.write_text(json.dumps(json_fragment(results, horizon), indent=2) + "\n")


if __name__ == "__main__":
    main()
