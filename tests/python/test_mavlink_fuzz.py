"""Smoke run of ``fuzz/python/fuzz_mavlink.py`` (the MAVLink half of ``make fuzz``).

Each target drives a real ``rover_link.Link`` over loopback sockets (UDP
datagrams, a TCP byte stream standing in for the serial port) or hands decoded
messages to it, and checks that nothing raises, that well-formed frames survive
the garbage around them and that the telemetry drive.py reads stays within the
car's physical range. A few hundred examples each, derandomized (a fixed example
sequence, no example database): deterministic, never flaky. ``make fuzz`` runs
the same targets with a high count.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = 200


def load_fuzzer() -> ModuleType:
    path = ROOT / "fuzz" / "python" / "fuzz_mavlink.py"
    spec = importlib.util.spec_from_file_location("fuzz_mavlink", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules["fuzz_mavlink"] = mod
    spec.loader.exec_module(mod)
    return mod


FUZZ = load_fuzzer()


@pytest.mark.parametrize("target", sorted(FUZZ.TARGETS))
def test_mavlink_fuzz_target_holds(target: str) -> None:
    FUZZ.CALLS[0] = 0
    FUZZ.TARGETS[target](EXAMPLES, derandomize=True)
    assert FUZZ.CALLS[0] >= EXAMPLES // 2, "hypothesis stopped early: the strategy is too narrow"


def test_mavlink_fuzz_catches_an_unchecked_speed(monkeypatch: pytest.MonkeyPatch) -> None:
    """The harness can fail: with the physical-range check of VFR_HUD removed, the
    absurd ground speeds it generates reach the controller's readers."""
    monkeypatch.setattr(FUZZ.RL.TelemetryLimits, "speed_problem", lambda self, v: "")
    with pytest.raises(Exception):  # hypothesis' (grouped) AssertionError
        FUZZ.target_fields(EXAMPLES, derandomize=True)
