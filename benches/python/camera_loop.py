"""Camera loop: simulated frames per second per core, end to end.

Every frame of a testbed run with the camera in the loop is rendered by the
synthetic camera, read by the lane pipeline (tracker with odometry), turned
into the MPC's reference, solved, and the plant is integrated to the next
frame (30 frames/s, control at 30 Hz, plant at 180 Hz; the 1:10 car, its
camera and tuned MPC). The figure is frames per CPU second of the process
(``time.process_time``; the loop runs on one thread), with the one-off setup
(scenario, camera tables and world raster, pipeline) taken out: a run of two
frames is timed the same way and subtracted,

    frames/s = (frames_full - frames_short) / (cpu_full - cpu_short).

Both renderers are timed (``SimConfig.renderer``): ``fast`` (the world
raster) and ``reference`` (the exact analytic one, the default). The
``camera_loop.frames_per_s_per_core`` of bench.json is the fast renderer's
median over the scenarios.

Run from the repository root:
    python benches/python/camera_loop.py [--repeats R] [--json-out FILE]
"""

import argparse
import json
import statistics
import time
from pathlib import Path

from lanempc import testbed as tb

SCENARIOS = ["straight", "curve", "lane-change", "s-curve"]
RENDERERS = ["fast", "reference"]


def cpu_run(scenario: str, renderer: str, duration_s: float | None) -> tuple[int, float]:
    """(frames, CPU seconds) of one MPC run with the camera in the loop."""
    cfg = tb.SimConfig(perception="camera", renderer=renderer, duration_s=duration_s)
    t0 = time.process_time()
    r = tb.run(scenario, "mpc", cfg)
    return len(r["t"]), time.process_time() - t0


def frames_per_s(scenario: str, renderer: str, repeats: int) -> float:
    """Median over `repeats` of the steady frames per CPU second."""
    rates = []
    for _ in range(repeats):
        n_short, t_short = cpu_run(scenario, renderer, 2 / 30)
        n_full, t_full = cpu_run(scenario, renderer, None)
        rates.append((n_full - n_short) / max(t_full - t_short, 1e-9))
    return statistics.median(rates)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json-out", type=Path, help="write the bench.json fragment {'camera_loop': ...} here")
    args = ap.parse_args()
    table = {r: {s: frames_per_s(s, r, args.repeats) for s in SCENARIOS} for r in RENDERERS}
    print(f"camera loop, MPC, 1:10 car, frames per CPU second (median of {args.repeats}, setup excluded)")
    print(f"{'scenario':14s}" + "".join(f"{r:>12s}" for r in RENDERERS))
    for s in SCENARIOS:
        print(f"{s:14s}" + "".join(f"{table[r][s]:12.0f}" for r in RENDERERS))
    med = {r: statistics.median(table[r].values()) for r in RENDERERS}
    print("median        " + "".join(f"{med[r]:12.0f}" for r in RENDERERS)
          + f"   (fast / reference {med['fast'] / med['reference']:.1f}x)")
    if args.json_out:
        frag = {"camera_loop": {
            "frames_per_s_per_core": round(med["fast"], 1),
            "renderer": "fast",
            "reference_frames_per_s_per_core": round(med["reference"], 1),
            "per_scenario": {r: {s: round(v, 1) for s, v in table[r].items()} for r in RENDERERS},
            "repeats": args.repeats,
        }}
        args.json_out.write_text(json.dumps(frag, indent=2) + "\n")


if __name__ == "__main__":
    main()
