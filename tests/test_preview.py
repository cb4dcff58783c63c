from __future__ import annotations

import subprocess
import sys

from PIL import Image


def test_preview_writes_a_png(tmp_path):
    from ex2_gym.preview import main

    out = tmp_path / "p.png"
    assert main(["val/01", "-o", str(out), "--size", "96"]) == 0
    img = Image.open(out)
    assert img.size[0] > 800 and img.size[1] > 400


def test_preview_unknown_scene_exits_2_with_message(tmp_path):
    res = subprocess.run([sys.executable, "-m", "ex2_gym.preview", "test/42", "-o", str(tmp_path / "x.png")],
                         capture_output=True, text=True)
    assert res.returncode == 2
    assert "unknown procedural house 'test/42'" in res.stderr
    assert not (tmp_path / "x.png").exists()
