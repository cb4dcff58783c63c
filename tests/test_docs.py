"""The documentation site builds with ``mkdocs build --strict``: a broken link, a missing
included file or an API object that no longer exists fails it."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_docs_build_strict(tmp_path):
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(tmp_path / "site")],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    site = tmp_path / "site"
    assert (site / "api.html").is_file() and "ExploreExplainEnv" in (site / "api.html").read_text()
    assert (site / "board" / "index.html").is_file()  # the leaderboard page travels with the site
