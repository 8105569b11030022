"""Every script of examples/ runs to completion as a user would run it (a smoke test): exit code 0, its figures
printed, within a bounded time. Their numbers are checked where the library's own tests check the same calls."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
#: What each script must print (one line of its output, as a substring).
PRINTS = {
    "workspace_of_a_modified_design.py": "through home:",
    "custom_controller.py": "largest joint error",
    "model_error_of_another_design.py": "F_i = ",
    "joint_loads_along_a_trajectory.py": "peak force at B_i",
    "mujoco_run.py": "released: the platform moved",
}


def test_every_example_is_listed():
    assert sorted(p.name for p in EXAMPLES.glob("*.py")) == sorted(PRINTS)


@pytest.mark.parametrize("name", sorted(PRINTS))
def test_the_example_runs(name, tmp_path):
    run = subprocess.run([sys.executable, str(EXAMPLES / name)], cwd=tmp_path, capture_output=True, text=True,
                         timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    assert PRINTS[name] in run.stdout
