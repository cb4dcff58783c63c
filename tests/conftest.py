from __future__ import annotations

import os
import tempfile

import pytest

# Build scenes into a fresh cache for the test session, never the user's.
os.environ["EX2_GYM_CACHE"] = tempfile.mkdtemp(prefix="ex2-gym-test-cache-")


@pytest.fixture(scope="session")
def house():
    from ex2_gym.scenes import load_scene

    return load_scene("test/03")
