"""Print the README's benchmark table (markdown) from a bench.json written by
`make bench-json` (benches/python/bench_json.py).

    python benches/python/bench_table.py [bench.json]

Rows whose producer was missing in that run are printed as "not measured",
never with a number. Targets are issue 14's: lane chain <= 0.5 ms per
640x480 frame and >= 10x OpenCV; MPC step N = 30 p50 <= 15 us, p99 <= 150 us,
constrained steps >= 3x OSQP; camera loop >= 500 frames/s per core.
"""

import json
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]


def fmt(v: Any, unit: str) -> str:
    return "not measured" if v is None else f"{v:.3g} {unit}"


def ratio(a: Any, b: Any) -> str:
    return "-" if a is None or b is None or a == 0 else f"{b / a:.1f}x"


def lane_row(label: str, d: dict, target: str) -> str:
    a, o = d.get("lanempc_ms"), d.get("opencv_ms")
    ac, oc = d.get("lanempc_cpu_ms"), d.get("opencv_cpu_ms")
    cpu = f" (CPU time {fmt(ac, 'ms')} vs {fmt(oc, 'ms')}: {ratio(ac, oc)})" if ac is not None else ""
    return f"| {label} | {fmt(a, 'ms')} | OpenCV-python {fmt(o, 'ms')} | {ratio(a, o)}{cpu} | {target} |"


def table(b: dict) -> str:
    lane = b.get("lane", {})
    mpc = b.get("mpc", {})
    cam = b.get("camera_loop", {})
    meta = b.get("meta", {})
    rows = [
        "| work | lanempc | peer, same run | ratio (wall clock; CPU time) | target |",
        "| --- | --- | --- | --- | --- |",
    ]
    for key, label in [("udacity_1280x720", "lane chain, Udacity photos 1280x720, arc model"),
                       ("synthetic_640x480", "lane chain, synthetic 1:10 frames 640x480, arc model")]:
        d = lane.get(key, {})
        rows.append(lane_row(label, d, ">= 10x" + (", <= 0.5 ms" if "640x480" in key else "")))
        if d.get("polynomial"):
            rows.append(lane_row("same, polynomial model", d["polynomial"], ""))
    rows.append(f"| MPC step N = 30, p50 / p99 | {fmt(mpc.get('n30_p50_us'), 'us')} / {fmt(mpc.get('n30_p99_us'), 'us')}"
                " | | | <= 15 us / <= 150 us |")
    a, o = mpc.get("constrained_median_us"), mpc.get("osqp_constrained_median_us")
    rows.append(f"| MPC steps with active constraints, median | {fmt(a, 'us')} | OSQP {fmt(o, 'us')} | {ratio(a, o)} | >= 3x |")
    ref = cam.get("reference_frames_per_s_per_core")
    with_ref = f" ({cam.get('renderer', '?')} renderer; {fmt(ref, 'frames/s')} with the exact one)" if ref else ""
    rows.append(f"| camera loop (render, detect, control, plant) | {fmt(cam.get('frames_per_s_per_core'), 'frames/s')}"
                f"{with_ref} | | | >= 500 frames/s per core |")
    missing = ", ".join(m["key"] for m in meta.get("missing", [])) or "none"
    caption = (f"`{meta.get('command', 'make bench-json')}` on {meta.get('date', '?')}, commit {meta.get('commit', '?')}, "
               f"{meta.get('cpus', '?')} CPUs {meta.get('machine', '')}, 1-min load {meta.get('load_1min_before', '?')}"
               f" before / {meta.get('load_1min_after', '?')} after; not measured in that run: {missing}.")
    return "\n".join(rows) + "\n\n" + caption


def main() -> None:
    path = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "bench.json"
    print(table(json.loads(path.read_text())))


if __name__ == "__main__":
    main()
