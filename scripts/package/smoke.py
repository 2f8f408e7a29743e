"""Smoke test of an INSTALLED lanempc (a wheel or an sdist build in a fresh venv).

Run it from outside the checkout so that the installed package is imported, not
py/python: `make package-check` does. Checks what a user touches first: the
compiled module loads, the typed stub ships, a synthetic frame gives the lane the
renderer drew, a controller steers back to the centre line, a closed-loop run
stays in its lane.
"""

import math
import pathlib
import sys

import numpy as np

import lanempc
from lanempc import lane, mpc, testbed, vehicle

pkg = pathlib.Path(lanempc.__file__).parent
assert "site-packages" in str(pkg), f"imported {pkg}, not an installed package"
for f in ("py.typed", "_lanempc.pyi", "ros/__init__.py", "backends.py"):
    assert (pkg / f).is_file(), f"{f} is not in the installed package"

cam = lane.SynthCamera(lane.SynthConfig.f1tenth_default())
truth = cam.lane_truth(0.0, 0.1, 0.0)
est = lane.LanePipeline(lane.PipelineConfig.synthetic_f1tenth()).process(cam.render(0.0, 0.1, 0.0), speed=1.5)
assert est.status == "ok", est.status
assert abs(est.offset - truth["lateral_offset"]) < 0.02, (est.offset, truth)

p = vehicle.VehicleParams.f1tenth()
cmd, diag = mpc.Mpc(p, mpc.MpcConfig(v_ref=1.5)).step(
    vehicle.VehicleState(y=0.1, v=1.5), vehicle.Path.straight(length=20.0), 1 / 30
)
assert cmd.steer < 0 and diag.ok, (cmd.steer, diag.status)

r = testbed.run("curve", "mpc", testbed.SimConfig(perception="truth", duration_s=3.0))
c = r["summary"]["controllers"][0]
assert c["completed"] and c["rmse_lateral_m"] < 0.05, c
assert math.isfinite(c["rms_yaw_accel_radps2"])
print(f"lanempc {lanempc.__version__} from {pkg}: ok (python {sys.version.split()[0]}, numpy {np.__version__})")
