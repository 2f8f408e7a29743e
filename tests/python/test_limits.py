"""Issue 16 from Python, as a hostile user: every size a user controls is bounded
(an error naming the limit, never an abort), input files that are devices or FIFOs
are refused at once, output names stay inside ``out_dir``, runs too short for a
metric are errors, and the same rules hold as in the ``testbed`` command.

The calls that once aborted the interpreter (``horizon=100000``) or read until the
kernel killed it (a scenario symlinked to ``/dev/zero``) or blocked forever (a FIFO)
run in a subprocess with a 2 GB address-space limit and a timeout, so a regression
fails the test instead of the session or the machine.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import lanempc
from lanempc import LanempcError, lane, mpc, testbed as tb

ROOT = Path(__file__).resolve().parents[2]
CAL = ROOT / "data" / "udacity" / "CarND-Advanced-Lane-Lines" / "camera_cal"


def limited(code: str, timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    """Runs ``code`` in a fresh interpreter with 2 GB of address space (one BLAS
    thread, two malloc arenas and two rayon threads, so that the reservations of
    a many-core machine do not use the limit up)."""
    pre = "import resource; resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))\n"
    env = {
        **os.environ,
        "OPENBLAS_NUM_THREADS": "1",
        "OMP_NUM_THREADS": "1",
        "MALLOC_ARENA_MAX": "2",
        "RAYON_NUM_THREADS": "2",
    }
    return subprocess.run(
        [sys.executable, "-c", pre + code],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )


def expect_lanempc_error(code: str, *needles: str, timeout: float = 60.0) -> None:
    """``code`` must raise LanempcError whose message holds every needle (it prints
    it), in a subprocess that a regression aborts or blocks instead of this one
    (a timeout raises ``subprocess.TimeoutExpired``: the test fails)."""
    body = textwrap.indent(textwrap.dedent(code).strip(), "    ")
    wrapped = (
        "import lanempc\n"
        "try:\n"
        f"{body}\n"
        "except lanempc.LanempcError as e:\n"
        "    print('LanempcError:', e)\n"
        "else:\n"
        "    print('no error')\n"
    )
    r = limited(wrapped, timeout)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.startswith("LanempcError:"), r.stdout + r.stderr[-2000:]
    for n in needles:
        assert n in r.stdout, r.stdout


def test_horizon_is_bounded() -> None:
    # Issue: horizon=100000 tried to allocate 20 GB and aborted the interpreter.
    # MAX_HORIZON = 500 (mpc-core/src/mpc/config.rs), named in the message.
    expect_lanempc_error(
        "from lanempc import mpc\nmpc.Mpc(config=mpc.MpcConfig(horizon=100000))", "500"
    )
    with pytest.raises(LanempcError, match="500"):
        mpc.Mpc(config=mpc.MpcConfig(horizon=501))
    mpc.Mpc(config=mpc.MpcConfig(horizon=30))


@pytest.mark.parametrize("dev", ["/dev/zero", "/dev/urandom"])
def test_scenario_and_camera_files_that_are_devices_are_refused(tmp_path: Path, dev: str) -> None:
    toml, yaml = tmp_path / "road.toml", tmp_path / "camera.yaml"
    toml.symlink_to(dev)
    yaml.symlink_to(dev)
    expect_lanempc_error(f"from lanempc import testbed\ntestbed.Scenario.load({str(toml)!r})", "character device")
    expect_lanempc_error(f"from lanempc import lane\nlane.Camera.load({str(yaml)!r})", "character device")
    expect_lanempc_error(f"from lanempc import testbed\ntestbed.run({str(toml)!r}, 'pid')", "character device")


def test_a_fifo_does_not_block(tmp_path: Path) -> None:
    fifo = tmp_path / "road.toml"
    os.mkfifo(fifo)
    expect_lanempc_error(
        f"from lanempc import testbed\ntestbed.Scenario.load({str(fifo)!r})", "FIFO", timeout=30
    )


def files_under(p: Path) -> list[Path]:
    return [f for f in p.rglob("*") if f.is_file()]


@pytest.mark.parametrize("label", ["../escaped", "../../x", "/tmp/lanempc-abs-escape"])
def test_seed_experiment_writes_inside_out_dir(tmp_path: Path, label: str) -> None:
    sc = tmp_path / "sc.toml"
    sc.write_text(f'kind = "builtin"\nname = "straight"\nlabel = "{label}"\n')
    out = tmp_path / "a" / "b" / "out"
    rep = tb.seed_experiment(out, [str(sc)], config=tb.SimConfig(perception="truth", duration_s=0.5))
    assert rep["summaries"][0]["scenario"] == label
    assert all(Path(f).resolve().is_relative_to(out.resolve()) for f in rep["files"]), rep["files"]
    outside = [f for f in files_under(tmp_path) if not f.is_relative_to(out) and f != sc]
    assert outside == []
    assert not list(Path("/tmp").glob("lanempc-abs-escape_*"))
    assert any(f.suffix == ".csv" for f in files_under(out))


@pytest.mark.parametrize(
    "scenario,config,needle",
    [
        ('kind = "road"\nwaypoints = [[0, 0], [20, 0]]\nlane_width = 100\n', {}, "would stop before it starts"),
        ('kind = "road"\nwaypoints = [[0, 0], [0.001, 0]]\n', {}, "would stop before it starts"),
        ('kind = "builtin"\nname = "straight"\n', {"duration_s": 1e-9}, "control periods"),
        ('kind = "builtin"\nname = "straight"\n', {"end_margin_lane_widths": 1e9}, "would stop before it starts"),
        ('kind = "builtin"\nname = "straight"\n', {"speed": 1e9}, "top speed"),
        ('kind = "builtin"\nname = "straight"\n', {"speed": 1e308}, "top speed"),
        ('kind = "builtin"\nname = "straight"\ninitial = { e_y = 2.0 }\n', {}, "left the road"),
    ],
)
def test_runs_too_short_for_a_metric_are_errors(scenario: str, config: dict, needle: str) -> None:
    # Issue: these ran 0 or 1 control periods and came back completed with null metrics.
    sc = tb.Scenario.from_toml(scenario)
    cfg = tb.SimConfig(perception="truth", **config)
    with pytest.raises(LanempcError, match=needle):
        tb.run(sc, "pid", cfg)
    with pytest.raises(LanempcError, match=needle):
        tb.compare(sc, ["mpc", "pid"], cfg)


def test_two_periods_are_enough() -> None:
    r = tb.run("straight", "pid", tb.SimConfig(perception="truth", duration_s=2 / 30))
    s = r["summary"]["controllers"][0]
    assert s["samples"] == 2 and s["completed"] is True
    assert s["rmse_lateral_m"] is not None and s["rms_yaw_accel_radps2"] is not None


def test_repeated_controllers_are_refused_like_the_cli() -> None:
    cfg = tb.SimConfig(perception="truth", duration_s=0.2)
    for call in (
        lambda: tb.compare("straight", ["mpc", "mpc"], cfg),
        lambda: tb.sweep("straight", [1.0], ["pid", "lqr", "pid"], cfg),
    ):
        with pytest.raises(LanempcError, match="given twice"):
            call()


def test_calibration_photos_must_match_the_first_ones_size() -> None:
    import cv2

    photos = [cv2.imread(str(CAL / f"calibration{i}.jpg")) for i in (2, 3, 6)]
    assert all(p.shape == (720, 1280, 3) for p in photos)
    rotated = np.ascontiguousarray(np.rot90(photos[1]))
    with pytest.raises(LanempcError, match=r"images\[1\] is 720x1280"):
        lane.calibrate([photos[0], rotated, photos[2]], pattern=(9, 6))
    half = cv2.resize(photos[0], (640, 360))
    with pytest.raises(LanempcError, match=r"images\[0\] is 640x360 px, images\[1\] is 1280x720"):
        lane.calibrate([half, photos[1], photos[2]], pattern=(9, 6))


def test_chessboard_images_are_bounded() -> None:
    big = np.zeros((1, 16385), dtype=np.uint8)
    with pytest.raises(LanempcError, match="16384"):
        lane.find_chessboard_corners(big, (9, 6))
    with pytest.raises(LanempcError, match="1000"):
        lane.calibrate([np.zeros((48, 64), np.uint8)] * 3, pattern=(1001, 6))
