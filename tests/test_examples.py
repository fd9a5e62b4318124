"""The runnable examples run, at a small size, and write their figures."""

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.parametrize(
    ("script", "arguments", "figure"),
    [
        ("eq31_from_chi_squared.py", ["--samples", "20000"], "eq31_superstatistics.png"),
        ("nld_fast_diffusion.py", [], "nld_fast_diffusion.png"),
        ("nld_porous_medium_front.py", [], "nld_porous_medium_front.png"),
        ("nld_q_from_exponent.py", [], "nld_q_from_exponent.png"),
        ("nld_radial_2d.py", [], "nld_radial_2d.png"),
    ],
)
def test_example_runs(tmp_path, script, arguments, figure):
    completed = subprocess.run(
        [sys.executable, str(EXAMPLES / script), *arguments, "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert completed.returncode == 0, completed.stderr
    assert (tmp_path / figure).stat().st_size > 10_000
