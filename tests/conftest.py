from __future__ import annotations

import os
import tempfile
import threading

import pytest
from tqdm import tqdm

# Build scenes into a fresh cache for the test session, never the user's.
os.environ["EX2_GYM_CACHE"] = tempfile.mkdtemp(prefix="ex2-gym-test-cache-")

# mutmut (benchmark/mutation.sh) forks each mutant's test run from one process. tqdm's default
# write lock holds a multiprocessing semaphore that every fork shares: a run that ended holding it
# (a mutant whose bar fails to draw, or a run killed at its timeout) left every later run hung at
# its first bar. A thread lock is copied into each fork instead; with no monitor thread, no other
# thread can hold it when the fork happens.
tqdm.set_lock(threading.RLock())
tqdm.monitor_interval = 0


@pytest.fixture(scope="session")
def house():
    from ex2_gym.scenes import load_scene

    return load_scene("test/03")


@pytest.fixture(scope="session")
def oracle_mini_run(tmp_path_factory):
    """The shipped mini set (4 episodes of 1,000 steps) run by the bump control with the oracle
    captioner, as the README and getting-started run it, shared by the tests that read such a
    run (never written to): its folder and what the command printed. Under pytest-xdist the
    first worker to need it runs it, in the session's shared folder, and the others read it."""
    import json
    import os
    import subprocess

    from cli_run import run_cli
    from filelock import FileLock

    from ex2_gym.evaluation.cli import main

    base = tmp_path_factory.getbasetemp()  # under pytest-xdist, each worker's folder in the session's
    shared = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base  # one folder for the session
    out, printed = shared / "oracle-mini" / "mini", shared / "oracle-mini.json"
    with FileLock(str(shared / "oracle-mini.lock")):
        if not printed.is_file():
            res = run_cli(main, "--agent", "baselines.controls:bump", "--captioner", "baselines.captioners.oracle",
                          "--split", "mini", "--out", str(out), "--batch", "4")
            printed.write_text(json.dumps({"returncode": res.returncode, "stdout": res.stdout, "stderr": res.stderr}))
    done = json.loads(printed.read_text())
    res = subprocess.CompletedProcess(["ex2-bench"], done["returncode"], done["stdout"], done["stderr"])
    assert res.returncode == 0, res.stderr
    return out, res


@pytest.fixture
def terminal_sigint():  # type: ignore[no-untyped-def]
    """Ctrl-C as in a terminal, even when the suite itself runs in the background: a shell starts
    a background job with SIGINT ignored, and Python then raises no KeyboardInterrupt. Yields
    ``preexec``, which gives a child process the same (``subprocess.Popen(preexec_fn=...)``)."""
    import signal

    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield lambda: signal.signal(signal.SIGINT, signal.SIG_DFL)
    finally:
        signal.signal(signal.SIGINT, previous)
