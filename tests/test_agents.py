"""Loading agents and their checkpoints: clear errors, and no code run from a file."""

from __future__ import annotations

import json

import pytest

from ex2_gym.agents import AgentLoadError, load_agent


def test_agent_loading_errors():
    with pytest.raises(AgentLoadError, match=r"cannot import 'no_such_pkg\.agent'"):
        load_agent("no_such_pkg.agent")
    with pytest.raises(AgentLoadError, match="has no callable 'make_agent'"):
        load_agent("ex2_gym.taxonomy")
    with pytest.raises(AgentLoadError, match="lacks reset"):
        load_agent("ex2_gym.taxonomy:category_index", name="chair")
    agent = load_agent("baselines.random")
    agent.reset(3)
    a = [agent.act({}, {}) for _ in range(20)]
    agent.reset(3)
    assert a == [agent.act({}, {}) for _ in range(20)] and set(a) <= {0, 1, 2}


def test_checkpoint_that_does_not_match(tmp_path):
    import hashlib

    from baselines.policy import CHECKPOINTS, CheckpointError, PolicyAgent

    with pytest.raises(CheckpointError, match="not found"):
        PolicyAgent(tmp_path / "missing.pt")
    old = tmp_path / "old.zip"
    old.write_bytes(b"PK")
    old.with_suffix(".json").write_text(json.dumps({"format": "ex2-policy", "version": 1, "modality": "rgbd"}))
    with pytest.raises(CheckpointError, match=r"version-1 checkpoint .* can run code"):
        PolicyAgent(old)
    meta = json.loads((CHECKPOINTS / "ex2.json").read_text())
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not weights")
    bad.with_suffix(".json").write_text(json.dumps(meta))
    with pytest.raises(CheckpointError, match=r"SHA-256 .* does not match"):
        PolicyAgent(bad)
    bad.with_suffix(".json").write_text(json.dumps(meta | {"sha256": hashlib.sha256(b"not weights").hexdigest()}))
    with pytest.raises(CheckpointError, match="cannot load the policy weights"):
        PolicyAgent(bad)
    with pytest.raises(CheckpointError, match="trained on modality 'rgbd', not 'rgb'"):
        PolicyAgent(CHECKPOINTS / "ex2.pt", modality="rgb")


class _Payload:
    def __reduce__(self):
        import os

        return (os.system, (f"touch {_Payload.marker}",))


# The payload is pickled with the highest protocol on purpose (an attacker picks it), and
# torch's weights-only loader warns that it is not its default before it refuses the payload.
@pytest.mark.filterwarnings("ignore:Detected pickle protocol:UserWarning")
def test_a_pickle_payload_in_a_checkpoint_does_not_run(tmp_path):
    import hashlib
    import pickle

    from baselines.policy import CHECKPOINTS, CheckpointError, PolicyAgent

    _Payload.marker = tmp_path / "pwned"
    evil = tmp_path / "evil.pt"
    import torch

    torch.save({"policy": _Payload()}, evil, pickle_protocol=pickle.HIGHEST_PROTOCOL)
    meta = json.loads((CHECKPOINTS / "ex2.json").read_text())
    meta["sha256"] = hashlib.sha256(evil.read_bytes()).hexdigest()
    evil.with_suffix(".json").write_text(json.dumps(meta))
    with pytest.raises(CheckpointError, match="cannot load the policy weights"):
        PolicyAgent(evil)
    assert not _Payload.marker.exists()
