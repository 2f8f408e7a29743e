"""`make bench-json`: run the side-by-side benchmarks and merge their figures
into one bench.json at the repository root.

    python benches/python/bench_json.py [--out bench.json] [--quick]

Each producer is a script that measures lanempc and its peer in the same run
and writes one JSON fragment with `--json-out FILE`:

| key           | producer                           | figures                                                      |
| ------------- | ---------------------------------- | ------------------------------------------------------------ |
| `lane`        | benches/python/lane_pipeline.py    | udacity_1280x720 / synthetic_640x480: lanempc_ms, opencv_ms  |
| `mpc`         | benches/python/mpc_step.py         | n30_p50_us, n30_p99_us, constrained_median_us, osqp_constrained_median_us |
| `camera_loop` | benches/python/camera_loop.py      | frames_per_s_per_core                                        |

A producer that does not exist yet, or does not take `--json-out`, is
skipped with a message and listed under `meta.missing`: its key is absent
from bench.json (no figure is ever made up). A producer that fails makes
this script fail. `meta` records when, where and on which commit the run
was made, and the machine's load before and after. bench.json is a
measurement of one machine at one time, so it is not committed;
benches/python/bench_table.py prints the README's table from it.
"""

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# (key, script, extra arguments for --quick)
PRODUCERS = [
    ("lane", "benches/python/lane_pipeline.py", ["--repeats", "5"]),
    ("mpc", "benches/python/mpc_step.py", []),
    ("camera_loop", "benches/python/camera_loop.py", []),
]


def takes_json_out(script: Path) -> bool:
    """Whether the producer exists and documents `--json-out` in its --help."""
    if not script.is_file():
        return False
    r = subprocess.run([sys.executable, str(script), "--help"], capture_output=True, text=True, cwd=ROOT)
    return r.returncode == 0 and "--json-out" in r.stdout


def git_commit() -> str:
    r = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=ROOT)
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                           text=True, cwd=ROOT).stdout.strip()
    return (r.stdout.strip() or "unknown") + ("+dirty" if dirty else "")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "bench.json")
    ap.add_argument("--quick", action="store_true", help="fewer repeats (a smoke run, not for the README)")
    args = ap.parse_args()
    load_before = os.getloadavg()[0]
    out: dict = {}
    missing = []
    with tempfile.TemporaryDirectory() as tmp:
        for key, rel, quick in PRODUCERS:
            script = ROOT / rel
            if not takes_json_out(script):
                print(f"bench-json: skipping '{key}': {rel} is missing or has no --json-out", flush=True)
                missing.append({"key": key, "producer": rel})
                continue
            frag = Path(tmp) / f"{key}.json"
            cmd = [sys.executable, str(script), "--json-out", str(frag)] + (quick if args.quick else [])
            print(f"bench-json: {' '.join([Path(sys.executable).name, rel] + cmd[2:])}", flush=True)
            subprocess.run(cmd, check=True, cwd=ROOT)
            data = json.loads(frag.read_text())
            if key not in data:
                raise SystemExit(f"bench-json: {rel} wrote no '{key}' key")
            out[key] = data[key]
    out["meta"] = {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "commit": git_commit(),
        "command": "make bench-json" + (" (--quick)" if args.quick else ""),
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "cpus": os.cpu_count(),
        "load_1min_before": round(load_before, 2),
        "load_1min_after": round(os.getloadavg()[0], 2),
        "missing": missing,
    }
    args.out.write_text(json.dumps(out, indent=2) + "\n")
    print(f"bench-json: wrote {args.out}")


if __name__ == "__main__":
    main()
