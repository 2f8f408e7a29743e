"""QP replay: the project's QP layer (Rust, `qp_replay` binary: the dense dual
active-set solver, warm started, with persistent clarabel as its fallback;
and clarabel alone) against OSQP (persistent,
warm-started, through the `osqp` Python package) on the same recorded
sequences of condensed lateral-MPC QPs (`../shared/bench/qp_seq_N*.npz` beside
the checkout by default, see its README; not part of the repository).

Run from the repository root:

    python benches/python/qp_replay.py [--data DIR] [--repeats R]

It converts each .npz into the plain text format `qp_replay` reads (in a
temporary directory), runs `cargo run --release -p benches --bin qp_replay`,
times OSQP on the same QPs in this process, and prints one JSON object with
the median, p90 and p99 step times (µs) of each, the median over the steps
with active constraints (those whose unconstrained optimum the file marks
infeasible, `unc_feasible == False`) and the ratios OSQP / lanempc.

Timing definitions (same for both): one step = load the step's numbers into
the persistent solver (Rust: `DenseQp::update`; OSQP: `update(Px, q, l, u)`)
plus `solve`; per step the median over R passes of the sequence is kept,
then the median / p90 over the 400 steps is reported. OSQP settings:
eps_abs = eps_rel = 1e-6, polishing off, warm start on, verbose off.
"""

import argparse
import glob
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import osqp
import scipy.sparse as sp


def write_text(z, path):
    P, q, A, l, u, U = z["P"], z["q"], z["A"], z["l"], z["u"], z["U_star"]
    k, n = q.shape
    m = l.shape[1]
    with open(path, "w") as f:
        f.write(f"{k} {n} {m}\n")
        for i in range(k):
            for arr in (P[i].ravel(), q[i], A[i].ravel(), l[i], u[i], U[i]):
                f.write(" ".join(repr(float(v)) for v in arr))
                f.write("\n")


def osqp_replay(z, repeats):
    P, q, A, l, u, U = z["P"], z["q"], z["A"], z["l"], z["u"], z["U_star"]
    k, n = q.shape
    # Fixed patterns: full upper triangle of P, A's structural nonzeros.
    iu_r, iu_c = np.triu_indices(n)
    p_csc = sp.csc_matrix((np.ones(len(iu_r)), (iu_r, iu_c)), shape=(n, n))
    p_csc.sort_indices()
    a_csc = sp.csc_matrix(A[0])
    a_csc.sort_indices()
    # Index arrays that read a dense P into p_csc.data order.
    pr, pc = [], []
    for j in range(n):
        for idx in range(p_csc.indptr[j], p_csc.indptr[j + 1]):
            pr.append(p_csc.indices[idx])
            pc.append(j)
    pr, pc = np.array(pr), np.array(pc)
    p_csc.data[:] = P[0][pr, pc]
    solver = osqp.OSQP()
    solver.setup(
        P=p_csc, q=q[0], A=a_csc, l=l[0], u=u[0],
        eps_abs=1e-6, eps_rel=1e-6, polishing=False, warm_starting=True, verbose=False,
    )
    times = np.zeros((k, repeats))
    solve_times = np.zeros((k, repeats))
    err = 0.0
    err_u0 = 0.0
    iters = []
    for r in range(repeats):
        for i in range(k):
            px = P[i][pr, pc]
            t0 = time.perf_counter()
            solver.update(Px=px, q=q[i], l=l[i], u=u[i])
            t1 = time.perf_counter()
            res = solver.solve()
            t2 = time.perf_counter()
            times[i, r] = (t2 - t0) * 1e6
            solve_times[i, r] = (t2 - t1) * 1e6
            if r == 0:
                x = np.asarray(res.x)
                err = max(err, float(np.max(np.abs(x - U[i]))))
                err_u0 = max(err_u0, float(abs(x[0] - U[i][0])))
                iters.append(res.info.iter)
    per_step = np.median(times, axis=1)
    per_step_solve = np.median(solve_times, axis=1)
    return {
        **stats(per_step, z["unc_feasible"]),
        "median_solve_only_us": float(np.median(per_step_solve)),
        "mean_iterations": float(np.mean(iters)),
        "max_abs_err_vs_U_star": err,
        "max_abs_err_u0": err_u0,
    }


def stats(per_step_us, unc_feasible):
    """Median, p90 and p99 over all steps, and the medians over the steps with
    and without active constraints (the file's own flag, so every solver is
    split on the same steps)."""
    t = np.asarray(per_step_us, dtype=float)
    free = np.asarray(unc_feasible, dtype=bool)
    return {
        "median_us": float(np.median(t)),
        "p90_us": float(np.percentile(t, 90)),
        "p99_us": float(np.percentile(t, 99)),
        "constrained_median_us": float(np.median(t[~free])) if (~free).any() else None,
        "unconstrained_median_us": float(np.median(t[free])) if free.any() else None,
    }


def ours(rust, z):
    r = dict(rust)
    r.update(stats(r.pop("per_step_us"), z["unc_feasible"]))
    r["n_unconstrained_status"] = int(sum(r.pop("unconstrained")))
    return r


def main():
    ap = argparse.ArgumentParser()
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    ap.add_argument("--data", default=os.path.join(root, "..", "shared", "bench"))
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--no-build", action="store_true", help="skip cargo build (binary must exist)")
    args = ap.parse_args()
    files = sorted(glob.glob(os.path.join(args.data, "qp_seq_N*.npz")))
    if not files:
        sys.exit(f"no qp_seq_N*.npz in {args.data}")
    target = os.environ.get("CARGO_TARGET_DIR", "target")
    binary = os.path.join(target, "release", "qp_replay")
    if not args.no_build:
        subprocess.run(["cargo", "build", "--release", "-p", "benches", "--bin", "qp_replay"], check=True)
    out = {"osqp_version": osqp.__version__, "results": []}
    with tempfile.TemporaryDirectory() as tmp:
        for f in files:
            z = np.load(f)
            n = z["q"].shape[1]
            txt = os.path.join(tmp, f"qp_seq_N{n}.txt")
            write_text(z, txt)
            rust = json.loads(
                subprocess.run([binary, txt, str(args.repeats)], check=True, capture_output=True, text=True).stdout
            )
            o = osqp_replay(z, args.repeats)
            a = ours(rust["active_set"], z)
            out["results"].append(
                {
                    "N": n,
                    "steps": int(z["q"].shape[0]),
                    "unc_feasible_in_file": int(np.sum(z["unc_feasible"])),
                    "lanempc_active_set": a,
                    "lanempc_clarabel_only": ours(rust["clarabel_only"], z),
                    "osqp_warm": o,
                    "ratio_median_osqp_over_lanempc": o["median_us"] / a["median_us"],
                    "ratio_p99_osqp_over_lanempc": o["p99_us"] / a["p99_us"],
                    "ratio_constrained_osqp_over_lanempc": o["constrained_median_us"]
                    / a["constrained_median_us"],
                }
            )
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
