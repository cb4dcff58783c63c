"""Sweep bad inputs and faults across the commands, as a hostile but fair new user would (issue 32).

Every input is made at run time from ``--seed`` (nothing here is a file of the repository): a
fresh episode set, a real run of the random agent on it, its submission, speech records, and
then each of them damaged at random places, plus bad command-line values, misbehaving agents
and captioners, and signals mid-run. Each case runs the real command in a subprocess and is
classed by what a user sees:

- ``clear``: a non-zero exit with one line on stderr that names the problem, and no traceback;
- ``works``: exit 0 where the input is odd but valid (only for cases marked so, and for edits
  of fields no reader uses, which are listed for review);
- ``traceback``, ``hang`` (no exit within the case's limit), ``lost file`` (an input changed
  or vanished), ``temp left`` (a ``*.tmp*`` file remains) and ``silently wrong`` (exit 0 on an
  input that must be refused).

    python benchmark/bad_input_sweep.py --seed 11 --out sweep-11        # about 10 min on 2 cores
    python benchmark/bad_input_sweep.py --seed 11 --out sweep-11 --only set,submission

It writes ``OUT/cases.json`` (each case: group, what was done, command, outcome, stderr's
last lines) and prints the counts by group and outcome. It exits 1 when any case is a
traceback, a hang, a lost file, a temp file or silently wrong.
"""

from __future__ import annotations

import argparse
import copy
import gzip
import hashlib
import json
import os
import random
import re
import signal
import subprocess
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

BAD_OUTCOMES = ("traceback", "hang", "lost file", "temp left", "silently wrong")


@dataclass
class Case:
    group: str
    what: str
    argv: list[str]
    inputs: list[Path] = field(default_factory=list)  # files that must be intact afterwards
    may_work: bool = False  # exit 0 is right (the input is odd but valid)
    timeout: float = 120.0
    interrupt: tuple[float, int] | None = None  # (seconds, signal): sent mid-run
    check: Callable[[subprocess.CompletedProcess[str]], str | None] | None = None  # a further verdict


def _digest(paths: list[Path]) -> dict[str, str | None]:
    out: dict[str, str | None] = {}
    for p in paths:
        files = sorted(q for q in p.rglob("*") if q.is_file()) if p.is_dir() else [p]
        for q in files:
            out[str(q)] = hashlib.sha256(q.read_bytes()).hexdigest() if q.is_file() else None
    return out


def _temp_files(work: Path) -> set[Path]:
    return {q for q in work.rglob("*.tmp*")}


def run_case(case: Case, cwd: Path, env: dict[str, str], work: Path) -> dict[str, Any]:
    before = _digest(case.inputs)
    temps = _temp_files(work)
    started = time.monotonic()
    # as from a terminal: a sweep started in the background (nohup ... &) ignores SIGINT, and its children would too
    proc = subprocess.Popen(case.argv, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        if case.interrupt:
            delay, sig = case.interrupt
            try:
                proc.wait(timeout=delay)
            except subprocess.TimeoutExpired:
                # Ctrl-C and kill -9 reach the whole process group (as a terminal's Ctrl-C does); SIGTERM the command
                os.killpg(proc.pid, sig) if sig != signal.SIGTERM else proc.send_signal(sig)
        out, err = proc.communicate(timeout=case.timeout)
        rc: int | None = proc.returncode
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        rc = None
    result = subprocess.CompletedProcess(case.argv, rc if rc is not None else -9, out, err)
    after = _digest(case.inputs)
    lines = [ln for ln in err.splitlines() if ln.strip() and "it/s]" not in ln and "ep/s]" not in ln
             and "%|" not in ln and not ln.startswith(("Warning", "  warnings.warn"))]
    at_error = next((i for i, ln in enumerate(lines) if re.match(r"^[\w-]+( [\w-]+)?: error: ", ln)), None)
    if at_error is not None:
        lines = lines[at_error:]  # argparse's usage lines come before the error
    if rc is None:
        outcome = "hang"
    elif "Traceback (most recent call last)" in err or "Traceback (most recent call last)" in out:
        outcome = "traceback"
    elif any(after.get(k) != v for k, v in before.items()):
        outcome = "lost file"
    elif _temp_files(work) - temps and not (case.interrupt and case.interrupt[1] == signal.SIGKILL):
        outcome = "temp left"  # (kill -9 cannot clean up: its resume must cope, a case of its own)
    elif rc == 0:
        outcome = "works" if case.may_work else "silently wrong"
    else:
        outcome = "clear" if lines and len(lines) <= 2 else "unclear"
    if case.check and outcome not in ("traceback", "lost file", "temp left"):
        verdict = case.check(result)
        if verdict:
            outcome = verdict
    return {"group": case.group, "what": case.what, "argv": case.argv, "outcome": outcome, "rc": rc,
            "seconds": round(time.monotonic() - started, 1), "stderr": lines[-3:]}


# ---- damaging documents ------------------------------------------------------------------------


def _paths(doc: Any, prefix: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc[:3]):  # the first entries stand for the rest
            yield from _paths(v, (*prefix, i))


def _get(doc: Any, path: tuple[Any, ...]) -> Any:
    for p in path:
        doc = doc[p]
    return doc


#: Replacement values, by the JSON type of the value they replace: first those no field of that
#: type may hold (a wrong type, a non-finite number, a float where an integer was, text that is
#: not valid Unicode, deep nesting), then those that some fields of that type may hold (a
#: negative or huge number, an empty, odd or long string), which a reader may rightly accept.
WRONG: dict[str, list[tuple[str, Any]]] = {
    "int": [("1.7", 1.7), ("'40'", "40"), ("true", True), ("null", None), ("[]", []), ("NaN", float("nan")),
            ("Infinity", float("inf"))],
    "float": [("'40'", "40"), ("true", True), ("null", None), ("{}", {}), ("NaN", float("nan")),
              ("-Infinity", float("-inf"))],
    "str": [("7", 7), ("true", True), ("null", None), ("[]", []), ("lone surrogate", "a chair \ud800")],
    "bool": [("'false'", "false"), ("0", 0), ("null", None)],
    "list": [("7", 7), ("'x'", "x"), ("{}", {}), ("null", None)],
    "dict": [("7", 7), ("'x'", "x"), ("[]", []), ("null", None)],
}
ODD: dict[str, list[tuple[str, Any]]] = {
    "int": [("-5", -5), ("0", 0), ("2**64", 2**64)],
    "float": [("-5.0", -5.0), ("1e30", 1e30), ("0.0", 0.0)],
    "str": [("''", ""), ("'40'", "40"), ("'x' * 100000", "x" * 100_000), ("'../x'", "../x")],
    "bool": [], "list": [("[]", [])], "dict": [("{}", {})],
}


def _kind(value: Any) -> str:
    return {bool: "bool", int: "int", float: "float", str: "str", list: "list", dict: "dict"}.get(type(value), "str")


def damaged_documents(doc: dict[str, Any], rng: random.Random, n: int) -> Iterator[tuple[str, Any, bool]]:
    """``n`` copies of ``doc``, each with one field replaced, deleted or nested too deeply, or the
    whole document replaced: (what was done, the document, whether a reader may accept it)."""
    paths = [p for p in _paths(doc) if p]
    whole = [("the document is JSON null", None), ("the document is an array", [doc]), ("the document is 7", 7),
             ("the document is a string", "ex2"), ("the document is nested 100 000 deep", "DEEP")]
    made = 0
    while made < n:
        if rng.random() < 0.08:
            what, value = rng.choice(whole)
            made += 1
            yield what, value, False
            continue
        path = rng.choice(paths)
        out = copy.deepcopy(doc)
        parent, key = _get(out, path[:-1]), path[-1]
        roll = rng.random()
        if roll < 0.12 and isinstance(parent, dict):
            del parent[key]
            made += 1
            yield f"field {_name(path)} deleted", out, True  # an optional field may go
            continue
        kind = _kind(parent[key])
        if roll < 0.2:
            label, value, may = "deep nesting", "DEEP", False
        elif roll < 0.75 or not ODD[kind]:
            (label, value), may = rng.choice(WRONG[kind]), False
        else:
            (label, value), may = rng.choice(ODD[kind]), True
        if json.dumps(parent[key]) == json.dumps(value):
            continue  # the same value: not an edit
        parent[key] = value
        made += 1
        yield f"field {_name(path)} = {label}", out, may


def _name(path: tuple[Any, ...]) -> str:
    return "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in path).lstrip(".")


def dump(doc: Any) -> str:
    text = json.dumps(doc)
    return text.replace('"DEEP"', "[" * 100_000 + "]" * 100_000)


def damaged_bytes(data: bytes, rng: random.Random) -> Iterator[tuple[str, bytes, bool]]:
    """Damaged copies of a file's bytes: (what was done, the bytes, whether a reader may accept
    them: a flipped bit in a gzip header's timestamp, or UTF-16 JSON, leave the content whole)."""
    cut = rng.randrange(1, max(2, len(data) - 1))
    yield f"truncated at byte {cut} of {len(data)}", data[:cut], False
    flipped = bytearray(data)
    at = rng.randrange(len(data))
    flipped[at] ^= 1 << rng.randrange(8)
    yield f"one bit flipped at byte {at}", bytes(flipped), _same_content(data, bytes(flipped))
    yield "empty file", b"", False
    yield "random bytes", rng.randbytes(rng.randrange(1, 4096)), False
    yield "gzip of random bytes", gzip.compress(rng.randbytes(200)), False
    yield "UTF-16 text", data.decode("latin-1").encode("utf-16"), True  # JSON allows it


def _same_content(a: bytes, b: bytes) -> bool:
    """Whether ``b`` holds what ``a`` holds (gzip headers carry a timestamp no reader uses)."""
    try:
        return a[:2] == b"\x1f\x8b" and gzip.decompress(a) == gzip.decompress(b)
    except Exception:  # OSError, EOFError, zlib.error: b is damaged
        return False


# ---- the sweep ---------------------------------------------------------------------------------

AGENTS = '''
import os, sys, time
import numpy as np

class _Base:
    def reset(self, seed): self.t = 0
    def act(self, observation, info):
        self.t += 1
        return self.action()

def _agent(action):
    a = _Base(); a.action = action; return a

def hang(): return _agent(lambda: time.sleep(10**6))
def seven(): return _agent(lambda: 7)
def text(): return _agent(lambda: "forward")
def none(): return _agent(lambda: None)
def float_one(): return _agent(lambda: 1.5)
def raises(): return _agent(lambda: 1 / 0)
def exits(): return _agent(lambda: sys.exit(3))
def dies(): return _agent(lambda: os._exit(1) if _Base.__dict__ else 0)
def dies_zero(): return _agent(lambda: os._exit(0) if _Base.__dict__ else 0)  # "success", no results
def factory_dies(): os._exit(0)
def segfault():
    import ctypes
    return _agent(lambda: ctypes.string_at(0))
def numpy_int(): return _agent(lambda: np.int64(2))  # a valid action
def no_act():
    class A:
        def reset(self, seed): pass
    return A()
def factory_raises(): raise RuntimeError("no weights here")
def not_an_agent(): return 42

class _Cap:
    resolution = (32, 32)
    def __init__(self, say): self.say = say
    def describe(self, views): return self.say(views)

def cap_hang(): return _Cap(lambda v: time.sleep(10**6))
def cap_surrogate(): return _Cap(lambda v: ["a chair \\ud800"] * len(v))
def cap_number(): return _Cap(lambda v: [7] * len(v))
def cap_short(): return _Cap(lambda v: [])
def cap_string(): return _Cap(lambda v: "a room")
def cap_raises(): return _Cap(lambda v: 1 / 0)
def cap_exits(): return _Cap(lambda v: sys.exit(4))
def cap_dies(): return _Cap(lambda v: os._exit(0) if v else 0)
def cap_huge(): return _Cap(lambda v: ["a " * 10**6] * len(v))
'''


def prepare(out: Path, seed: int, env: dict[str, str]) -> dict[str, Path]:
    """A fresh set, a real run, its submission and speech records, all from ``seed``."""
    from ex2_gym.evaluation.episodes import draw_episode_set

    base = out / "base"
    base.mkdir(parents=True, exist_ok=True)
    set_path = base / "set.json"
    set_path.write_text(json.dumps(draw_episode_set(f"sweep-{seed}", "val", per_house=1, houses=2, seed=seed,
                                                    steps=40)))
    run = base / "run"
    subprocess.run(["ex2-bench", "--agent", "baselines.random", "--split", str(set_path), "--out", str(run)],
                   check=True, env=env, capture_output=True)
    sub = base / "run.ex2sub"
    subprocess.run(["ex2-bench", "submit", str(run), "-o", str(sub), "--split", str(set_path)], check=True, env=env,
                   capture_output=True)
    rng = random.Random(seed)
    speech = {"format": "ex2-speech-records", "version": 1, "episodes": [
        {"episode": f"val/0{i}#{j}", "captions": [
            {"step": 20 * (k + 1), "text": rng.choice(["a bedroom with a bed", "a kitchen with a chair and a table",
                                                     "a sofa beside a table"]),
             "category_fractions": {"bed": 0.2, "chair": 0.05, "table": 0.1}} for k in range(3)]}
        for i in range(2) for j in range(2)]}
    speech_path = base / "speech.json"
    speech_path.write_text(json.dumps(speech))
    plugins = base / "plugins"
    plugins.mkdir(exist_ok=True)
    (plugins / "sweep_agents.py").write_text(AGENTS)
    hang = ("import time\n\nclass A:\n    def reset(self, seed):\n        {reset}\n"
            "    def act(self, o, i):\n        return 0\n")
    (plugins / "sweep_import_hangs.py").write_text("import time\ntime.sleep(10**6)\n")
    (plugins / "sweep_factory_hangs.py").write_text(hang.format(reset="pass") + "\ndef make_agent():\n"
                                                    "    time.sleep(10**6)\n")
    (plugins / "sweep_reset_hangs.py").write_text(hang.format(reset="time.sleep(10**6)") + "\ndef make_agent():\n"
                                                  "    return A()\n")
    return {"set": set_path, "run": run, "sub": sub, "speech": speech_path, "plugins": plugins}


def cases(base: dict[str, Path], work: Path, rng: random.Random, per_format: int) -> Iterator[Case]:
    n = iter(range(10**6))

    def fresh(suffix: str = "") -> Path:
        return work / f"c{next(n):04d}{suffix}"

    set_doc = json.loads(base["set"].read_text())
    bench = ["ex2-bench", "--agent", "baselines.random"]  # every episode of the set: each damaged one runs
    # episode sets, checksum kept (the edit must be noticed) and recomputed (the field must be refused)
    from ex2_gym.evaluation.episodes import finish_set

    for what, doc, may in damaged_documents(set_doc, rng, per_format):
        for fixed in (False, True):
            if fixed and re.match(r"field (format|version|checksum)\b", what):
                continue  # the writer sets these three: a recomputed set is the valid one again
            body = doc
            if fixed and isinstance(doc, dict) and "episodes" in doc:
                try:
                    body = finish_set({k: v for k, v in doc.items() if k not in ("format", "version", "checksum")})
                except Exception:  # the writer refuses it: the reader is tried on it as it is
                    body = doc
            path = fresh(".json")
            path.write_text(dump(body))
            yield Case("episode set", f"{what}{' (checksum recomputed)' if fixed else ''}",
                       [*bench, "--split", str(path), "--out", str(fresh())], [path],
                       may_work=fixed and may)
    for what, data, may in damaged_bytes(base["set"].read_bytes(), rng):
        path = fresh(".json")
        path.write_bytes(data)
        yield Case("episode set", what, [*bench, "--split", str(path), "--out", str(fresh())], [path], may_work=may)
    # submissions: replayed by ex2-bench score
    sub = json.loads(gzip.decompress(base["sub"].read_bytes()))
    score = ["ex2-bench", "score", "--split", str(base["set"])]
    for what, doc, may in damaged_documents(sub, rng, per_format):
        path = fresh(".ex2sub")
        path.write_bytes(gzip.compress(dump(doc).encode()))
        yield Case("submission", what, [*score, str(path), "--out", str(fresh())], [path], may_work=may)
    for what, data, may in damaged_bytes(base["sub"].read_bytes(), rng):
        path = fresh(".ex2sub")
        path.write_bytes(data)
        yield Case("submission", what, [*score, str(path), "--out", str(fresh())], [path],
                   may_work=may and what != "UTF-16 text")  # a gzip file, not text
    # episode records read back on resume
    records = sorted((base["run"] / "records").glob("*.json"))
    record = json.loads(records[0].read_text())
    for what, doc, may in damaged_documents(record, rng, per_format):
        run = fresh()
        subprocess.run(["cp", "-r", str(base["run"]), str(run)], check=True)
        target = run / "records" / records[0].name
        target.write_text(dump(doc))
        yield Case("episode record", what, ["ex2-bench", "--agent", "baselines.random", "--split", str(base["set"]),
                                            "--out", str(run)], [target], may_work=may)
    # speech records scored by ex2-score-captions
    speech = json.loads(base["speech"].read_text())
    for what, doc, may in damaged_documents(speech, rng, per_format):
        path = fresh(".json")
        path.write_text(dump(doc))
        yield Case("speech records", what, ["ex2-score-captions", str(path)], [path], may_work=may)
    for what, data, may in damaged_bytes(base["speech"].read_bytes(), rng):
        path = fresh(".json")
        path.write_bytes(data)
        yield Case("speech records", what, ["ex2-score-captions", str(path)], [path], may_work=may)
    # checkpoints and run.json of ex2-train, captioner weights
    for what, data, _ in damaged_bytes(Path("baselines/checkpoints/coverage.pt").read_bytes(), rng):
        path = fresh(".pt")
        path.write_bytes(data)
        yield Case("checkpoint", f"policy {what}", ["ex2-bench", "--agent", "baselines.ex2", "--agent-option",
                                                   f"checkpoint={path}", "--split", str(base["set"]), "--episodes", "1",
                                                   "--out", str(fresh())], [path])
        yield Case("checkpoint", f"captioner pack of a {what}", ["ex2-captions", "pack", str(path), "-o",
                                                                 str(fresh(".pt"))], [path])
    yield from argument_cases(base, fresh, rng)
    yield from round_three_cases(base, fresh)
    yield from fault_cases(base, fresh)


def argument_cases(base: dict[str, Path], fresh: Callable[[str], Path], rng: random.Random) -> Iterator[Case]:
    s = str(base["set"])
    bench = ["ex2-bench", "--agent", "baselines.random", "--split", s, "--episodes", "1"]
    bad_numbers = ["-1", "0", "1.5", "abc", "", "nan", "inf", "1e99", "9" * 30]
    for option in ("--workers", "--batch", "--episodes", "--speaker-period"):
        for value in rng.sample(bad_numbers, 4):
            yield Case("argument", f"ex2-bench {option} {value!r}", [*bench, option, value, "--out", str(fresh(""))])
    for value in ("-1", "nan", "abc", "inf"):
        yield Case("argument", f"--step-timeout {value!r}", [*bench, "--step-timeout", value, "--out", str(fresh(""))])
    for opt in ("deterministic=maybe", "deterministic=False", "modality=thermal", "checkpoint=/", "speed=3",
                "=1", "deterministic", "device=gpu7", "deterministic=1"):
        yield Case("argument", f"--agent-option {opt}", ["ex2-bench", "--agent", "baselines.curiosity",
                                                          "--agent-option", opt, "--split", s, "--episodes", "1",
                                                          "--out", str(fresh(""))],
                   may_work=opt == "deterministic=False")  # true and false in any case are booleans
    for opt in ("layers=7", "beam=0", "beam=-2", "layers=two", "checkpoint=/nonexistent.pt"):
        yield Case("argument", f"--captioner-option {opt}", [*bench, "--captioner", "baselines.captioners.transformer",
                                                              "--captioner-option", opt, "--out", str(fresh(""))])
    for spec in ("baselines", "baselines.nothing", "os:getcwd", "baselines.random:nope", "/", "", "..x", "json"):
        yield Case("argument", f"--agent {spec!r}", ["ex2-bench", "--agent", spec, "--split", s, "--episodes", "1",
                                                     "--out", str(fresh(""))])
    for split in ("tset", "/", str(base["run"]), "val/00", ""):
        yield Case("argument", f"--split {split!r}", ["ex2-bench", "--agent", "baselines.random", "--split", split,
                                                      "--episodes", "1", "--out", str(fresh(""))])
    long = str(fresh("")) + "/" + "x" * 300
    under_file = base["set"] / "run"
    yield Case("output", "--out of 300 characters", [*bench, "--out", long])
    yield Case("output", "--out under a file", [*bench, "--out", str(under_file)], [base["set"]])
    yield Case("output", "--out ''", [*bench, "--out", ""])
    yield Case("output", "--out a user's folder", [*bench, "--out", str(base["plugins"])], [base["plugins"]])
    yield Case("output", "--out the set file", [*bench, "--out", s], [base["set"]])
    yield Case("output", "ex2-score-captions -o its input", ["ex2-score-captions", str(base["speech"]), "-o",
                                                             str(base["speech"])], [base["speech"]])
    yield Case("output", "ex2-score-captions -o a folder", ["ex2-score-captions", str(base["speech"]), "-o",
                                                            str(base["plugins"])], [base["speech"]])
    yield Case("output", "submit -o its own run folder", ["ex2-bench", "submit", str(base["run"]), "--split", s, "-o",
                                                          str(base["run"])], [base["run"]])
    yield Case("output", "submit -o under a file", ["ex2-bench", "submit", str(base["run"]), "--split", s, "-o",
                                                    str(base["set"] / "x.ex2sub")], [base["run"], base["set"]])
    yield Case("output", "score --out its submission", ["ex2-bench", "score", str(base["sub"]), "--split", s, "--out",
                                                        str(base["sub"])], [base["sub"]])
    yield Case("output", "pack -o its input", ["ex2-captions", "pack", "baselines/checkpoints/captioner-L1.pt", "-o",
                                               "baselines/checkpoints/captioner-L1.pt"],
               [Path("baselines/checkpoints/captioner-L1.pt")])
    for name in ("../../x", "a/b", "", "x" * 300, "é"):
        yield Case("argument", f"ex2-scene episodes --name {name!r}",
                   ["ex2-scene", "episodes", "val/00", "-o", str(fresh(".json")), "--name", name])
    train = ["ex2-train", "--steps", "64", "--n-envs", "1", "--n-steps", "32", "--batch-size", "32"]
    for args in (["--gamma", "2"], ["--gamma", "0"], ["--warmup-steps", "-5"], ["--curiosity-options", "penalty=nan"],
                 ["--curiosity-options", "{"], ["--steps", "-1"], ["--learning-rate", "inf"], ["--n-envs", "0"],
                 ["--modality", "thermal"], ["--resolution", "3"], ["--recipe", "v9"], ["--device", "tpu"]):
        yield Case("argument", f"ex2-train {' '.join(args)}", [*train, *args, "--out", str(fresh(""))])
    yield Case("argument", "--ray-address without --backend ray", [*bench, "--ray-address", "127.0.0.1:1", "--out",
                                                                   str(fresh(""))])
    yield Case("argument", "--backend ray at an address where nothing listens",
               [*bench, "--backend", "ray", "--ray-address", "127.0.0.1:9", "--out", str(fresh(""))], timeout=180)


def round_three_cases(base: dict[str, Path], fresh: Callable[[str], Path]) -> Iterator[Case]:
    """Issue 44's classes: values out of range, names that are paths, sizes that never end, and
    plugins that hang before their first act()."""
    s = str(base["set"])
    train = ["ex2-train", "--steps", "64", "--n-envs", "1", "--n-steps", "32", "--batch-size", "32"]
    for option in ("beta=5", "lam=-1", "eta=-3", "penalty_after=-2", "reward_norm=bogus", "novelty_bonus=-1"):
        yield Case("round 3", f"ex2-train --curiosity-options {option}",
                   [*train, "--curiosity-options", option, "--out", str(fresh(""))])
    yield Case("round 3", "ex2-train --export x.json (the metadata would go over the weights)",
               [*train, "--export", str(fresh(".json")), "--out", str(fresh(""))])
    yield Case("round 3", "--agent-option chunk=2.7", ["ex2-bench", "--agent", "baselines.ex2", "--agent-option",
                                                       "chunk=2.7", "--split", s, "--episodes", "1",
                                                       "--out", str(fresh(""))])
    yield Case("round 3", "ex2-scene info --floor-z nan", ["ex2-scene", "info", "val/00", "--floor-z", "nan"])
    yield Case("round 3", "ex2-scene episodes --per-scene 1000000000",
               ["ex2-scene", "episodes", "val/00", "--per-scene", "1000000000", "-o", str(fresh(".json"))],
               timeout=60)
    doc = json.loads(base["set"].read_text())
    doc["steps"] = 10**30
    huge = fresh(".json")
    huge.write_text(json.dumps(doc))
    yield Case("round 3", "a set of 10**30 steps an episode", ["ex2-bench", "--agent", "baselines.random", "--split",
                                                               str(huge), "--out", str(fresh(""))], [huge], timeout=60)
    checkout = fresh("")
    (checkout / "benchmark" / "results").mkdir(parents=True)
    (checkout / "leaderboard.md").write_text("board\n")
    keep = checkout / "benchmark" / "withdrawn.json"
    keep.write_text("[]\n")
    for row in ("../withdrawn", "../../leaderboard", "/etc/passwd"):
        yield Case("round 3", f"publish.py --withdraw {row!r}",
                   [sys.executable, "benchmark/publish.py", "--withdraw", row, "--why", "x", "--checkout",
                    str(checkout)], [keep, checkout / "leaderboard.md"])
    for factory in ("import_hangs", "factory_hangs", "reset_hangs"):
        yield Case("round 3", f"an agent whose {factory.replace('_', ' ')} (--step-timeout 5)",
                   ["ex2-bench", "--agent", f"sweep_{factory}", "--split", s, "--episodes", "1", "--step-timeout", "5",
                    "--out", str(fresh(""))], timeout=120)


def fault_cases(base: dict[str, Path], fresh: Callable[[str], Path]) -> Iterator[Case]:
    s = str(base["set"])
    for factory, workers in (("hang", 1), ("seven", 1), ("text", 1), ("none", 1), ("float_one", 1), ("raises", 1),
                             ("exits", 1), ("dies", 2), ("dies_zero", 1), ("dies_zero", 2), ("factory_dies", 1),
                             ("segfault", 2), ("no_act", 1), ("factory_raises", 1),
                             ("not_an_agent", 1), ("numpy_int", 1)):
        yield Case("misbehaving agent", f"{factory} (--workers {workers})",
                   ["ex2-bench", "--agent", f"sweep_agents:{factory}", "--split", s, "--episodes", "2", "--workers",
                    str(workers), "--step-timeout", "5", "--out", str(fresh(""))], may_work=factory == "numpy_int")
    for factory in ("cap_hang", "cap_surrogate", "cap_number", "cap_short", "cap_string", "cap_raises", "cap_exits",
                    "cap_dies", "cap_huge"):
        yield Case("misbehaving captioner", factory,
                   ["ex2-bench", "--agent", "baselines.random", "--captioner", f"sweep_agents:{factory}", "--split", s,
                    "--episodes", "1", "--step-timeout", "5", "--out", str(fresh(""))])
    long_set = fresh(".json")
    from ex2_gym.evaluation.episodes import draw_episode_set

    long_set.write_text(json.dumps(draw_episode_set("sweep-long", "val", per_house=2, houses=2, seed=3, steps=1000)))
    whole = fresh("")
    run = ["ex2-bench", "--agent", "baselines.random", "--split", str(long_set)]
    yield Case("signal", "uninterrupted run (the reference)", [*run, "--out", str(whole)], may_work=True)
    for sig, name in ((signal.SIGINT, "Ctrl-C"), (signal.SIGTERM, "SIGTERM"), (signal.SIGKILL, "kill -9")):
        out = fresh("")
        yield Case("signal", f"{name} mid-run", [*run, "--out", str(out)], interrupt=(9.0, sig),
                   check=_interrupted(sig))
        yield Case("signal", f"resume after {name}: the same records as uninterrupted", [*run, "--out", str(out)],
                   may_work=True, check=_same_records(out, whole))


def _interrupted(sig: int) -> Callable[[subprocess.CompletedProcess[str]], str | None]:
    def check(proc: subprocess.CompletedProcess[str]) -> str | None:
        if sig == signal.SIGKILL:  # nothing can speak after kill -9: what counts is the resume (the next case)
            return "works" if proc.returncode in (-signal.SIGKILL, 0) else "unclear"
        expected = 130 if sig == signal.SIGINT else 143
        if proc.returncode == 0:
            return "works"  # it finished before the signal
        return "clear" if proc.returncode == expected and len(proc.stderr.strip().splitlines()[-1:]) == 1 \
            and "kept" in proc.stderr else "unclear"

    return check


def _same_records(out: Path, whole: Path) -> Callable[[subprocess.CompletedProcess[str]], str | None]:
    def check(proc: subprocess.CompletedProcess[str]) -> str | None:
        a = {p.name: p.read_bytes() for p in (out / "records").glob("*.json")}
        b = {p.name: p.read_bytes() for p in (whole / "records").glob("*.json")}
        return None if a and a == b else "silently wrong"

    return check


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=int(time.time()) % 100_000)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--per-format", type=int, default=25, help="damaged copies of each document format")
    parser.add_argument("--only", default="", help="comma-separated groups to run (default: all)")
    args = parser.parse_args(argv)
    root = Path(__file__).resolve().parents[1]
    out = args.out.resolve()
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONWARNINGS="ignore")
    base = prepare(out, args.seed, env)
    env["PYTHONPATH"] = os.pathsep.join([str(base["plugins"]), env.get("PYTHONPATH", "")])
    work = out / "cases"
    work.mkdir(exist_ok=True)
    rng = random.Random(args.seed)
    only = {g.strip() for g in args.only.split(",") if g.strip()}
    results = []
    for case in cases(base, work, rng, args.per_format):
        if only and case.group not in only:
            continue
        results.append(run_case(case, root, env, work))
        r = results[-1]
        print(f"{r['outcome']:>14}  {r['group']}: {r['what']}  ({r['seconds']} s)", flush=True)
        (out / "cases.json").write_text(json.dumps({"seed": args.seed, "cases": results}, indent=1))
    counts = Counter((r["group"], r["outcome"]) for r in results)
    groups = sorted({g for g, _ in counts})
    outcomes = sorted({o for _, o in counts})
    print(f"\nseed {args.seed}: {len(results)} cases")
    print("| group | " + " | ".join(outcomes) + " |\n|---|" + "---|" * len(outcomes))
    for g in groups:
        print(f"| {g} | " + " | ".join(str(counts.get((g, o), 0)) for o in outcomes) + " |")
    total = Counter(r["outcome"] for r in results)
    print("| all | " + " | ".join(str(total.get(o, 0)) for o in outcomes) + " |")
    return 1 if any(total.get(o) for o in BAD_OUTCOMES) else 0


if __name__ == "__main__":
    sys.exit(main())
