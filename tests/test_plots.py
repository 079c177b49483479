"""``quadctl.sim.plots`` leaves the user's matplotlib backend alone."""

from __future__ import annotations

import os
import subprocess
import sys

_SCRIPT = """
import sys
import matplotlib
if len(sys.argv) > 2:
    matplotlib.use(sys.argv[2])  # the user's choice in the script, before quadctl draws
from quadctl.sim.plots import file_figures, pyplot
fig, ax = file_figures().subplots(figsize=(2, 1))
ax.plot([0, 1], [0, 1])
fig.savefig(sys.argv[1], dpi=50)
print("pyplot imported by a file figure:", "matplotlib.pyplot" in sys.modules)
print("backend:", pyplot().get_backend())
"""


def _run(tmp_path, *use, **env):
    png = tmp_path / "f.png"
    base = {
        k: v for k, v in os.environ.items() if k not in ("MPLBACKEND", "DISPLAY", "WAYLAND_DISPLAY")
    }
    out = subprocess.run(
        [sys.executable, "-c", _SCRIPT, str(png), *use],
        env={**base, **env},
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"  # rendered by Agg all the same
    return out


def test_files_are_drawn_without_pyplot_and_the_users_backend_is_kept(tmp_path):
    out = _run(tmp_path, MPLBACKEND="svg")  # a backend the user chose (not Agg)
    assert "pyplot imported by a file figure: False" in out
    assert "backend: svg" in out


def test_headless_without_a_chosen_backend_gets_agg(tmp_path):
    assert "backend: agg" in _run(tmp_path).lower()


def test_a_backend_chosen_with_matplotlib_use_is_kept_headless(tmp_path):
    out = _run(tmp_path, "svg")  # matplotlib.use("svg") in the user's script, no display
    assert "backend: svg" in out
    assert "pyplot imported by a file figure: False" in out
