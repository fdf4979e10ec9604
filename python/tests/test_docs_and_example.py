"""The Python guide's code runs as written, and the example writes its orbits."""

import os
import re
import subprocess
import sys

import numpy as np

from conftest import REPO, assert_not_blank, read_png


def test_every_python_block_of_the_guide_runs(tmp_path, monkeypatch):
    text = (REPO / "docs" / "python.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert len(blocks) >= 2
    monkeypatch.chdir(tmp_path)
    for block in blocks:
        exec(compile(block, "docs/python.md", "exec"), {})
    assert_not_blank(read_png(tmp_path / "ball.png"))


def test_the_example_renders_an_array_and_a_nifti_file_in_orbits(tmp_path):
    done = subprocess.run([sys.executable, str(REPO / "python" / "examples" / "orbit.py"),
                           "--frames", "3", "--size", "96", "80", "--out", str(tmp_path)],
                          capture_output=True, text=True, env=dict(os.environ))
    assert done.returncode == 0, done.stderr
    for kind in ("array", "nifti"):
        frames = [read_png(tmp_path / kind / f"frame{k:03}.png") for k in range(3)]
        for frame in frames:
            assert frame.shape == (80, 96, 3)
            assert_not_blank(frame, share=0.03)
        assert not np.array_equal(frames[0], frames[1]), f"the {kind} orbit does not turn"
    assert "shell.nii" in done.stdout
