"""The README's Python example runs as written (from the repository root)."""

import os
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_readme_python_example_runs(capsys) -> None:
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "README has no python example"
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        ns: dict = {}
        exec(compile(blocks[0], "README.md", "exec"), ns)
    finally:
        os.chdir(cwd)
    out = capsys.readouterr().out
    assert "ok" in out  # the lane on the photo was found
    assert ns["est"].status == "ok"
    assert ns["x"].shape == (101, 7)
    assert ns["frame"].shape == (480, 640, 3)
    assert "4/4" in out  # the sweep reported its progress (2 speeds x MPC, PID)
