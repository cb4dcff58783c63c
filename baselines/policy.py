"""Agents that act with a trained PPO policy (``baselines.curiosity``, ``baselines.ex2``).

A shipped checkpoint is a pair: the policy weights and ``NAME.json``, their metadata: format
version, modality, the policy's inputs and architecture, the curiosity configuration, training
steps, seed, the command that produced it and its wall time.

- version 2 (``NAME.pt``): a plain ``state_dict`` read with ``torch.load(weights_only=True)``
  into a network rebuilt from the metadata, after its SHA-256 (``sha256`` in the metadata) is
  checked; the policy sees the image stack and, with inputs ``image+state`` or
  ``image+history``, its last 1 or 5 actions and the collision flag
  (:func:`ex2_gym.wrappers.policy_state`). Nothing in it can run code.
- version 1 (``NAME.zip``, stable-baselines3's ``policy.save``) is refused: loading it unpickles,
  which can run code. ``python -m baselines.policy convert OLD.zip`` (for a file you trust)
  writes the same weights as version 2; the first shipped checkpoints were converted so.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field

from ex2_gym.schema import Document, one_of, parse_json, validate
from ex2_gym.wrappers import MODALITIES, PAPER_STACK, POLICY_INPUTS, FrameStack, policy_state, state_size

CHECKPOINT_FORMAT = "ex2-policy"
CHECKPOINT_VERSION = 2
CHECKPOINTS = Path(__file__).parent / "checkpoints"


class CheckpointError(ValueError):
    """A checkpoint that is missing, unreadable or does not fit the agent."""


class PolicySection(Document):
    inputs: Annotated[str, one_of(POLICY_INPUTS)] = "image"
    kwargs: dict[str, Any] = {}


class PolicyManifest(Document):
    """What loading a version-2 checkpoint reads of ``NAME.json`` (the rest is provenance)."""

    format: Literal["ex2-policy"]
    version: Literal[2]
    modality: Annotated[str, one_of(MODALITIES)]
    policy: PolicySection = PolicySection()
    sha256: Annotated[str, Field(pattern=r"^[0-9a-f]{64}$")]


def read_metadata(path: Path) -> dict[str, Any]:
    """The checkpoint's ``NAME.json``, checked as :class:`PolicyManifest`."""
    meta_path = path.with_suffix(".json")
    if path.is_dir():
        raise CheckpointError(f"checkpoint {path} is a folder; pass the exported policy file (NAME.pt, with its "
                              "NAME.json beside it), e.g. checkpoint=baselines/checkpoints/ex2.pt")
    if not path.is_file() or not meta_path.is_file():
        raise CheckpointError(
            f"checkpoint {path} (and its {meta_path.name}) not found; train one with ex2-train "
            "or pass checkpoint=PATH"
        )
    fix = "; re-export the checkpoint with ex2-train --export"
    meta = parse_json(meta_path.read_bytes(), str(meta_path), CheckpointError, fix)
    if isinstance(meta, dict) and meta.get("format") == CHECKPOINT_FORMAT and meta.get("version") == 1:
        raise CheckpointError(
            f"{meta_path}: a version-1 checkpoint (stable-baselines3 zip) is not loaded, because loading it "
            f"unpickles and can run code; if you trust the file, convert it with python -m baselines.policy "
            f"convert {path}")
    validate(PolicyManifest, meta, str(meta_path), CheckpointError, fix, what="a policy checkpoint's metadata")
    return dict(meta)


class PolicyAgent:
    """Preprocesses raw observations like training did (gray/depth, 84x84, stack of 4) and
    samples the policy's action with a generator seeded at every reset."""

    def __init__(self, checkpoint: str | Path, modality: str | None = None, deterministic: bool = False,
                 resolution: tuple[int, int] | None = None, chunk: int | None = None, device: str = "cpu") -> None:
        from ex2_gym.device import resolve_device

        if not isinstance(deterministic, bool):
            raise ValueError(f"deterministic={deterministic!r}: expected true or false "
                             "(--agent-option deterministic=true)")
        path = Path(checkpoint)
        self.device = resolve_device(device, "device=")
        meta = read_metadata(path)
        self.metadata = meta
        self.modality = meta["modality"]
        if modality is not None and modality != self.modality:
            raise CheckpointError(
                f"checkpoint {path} was trained on modality {self.modality!r}, not {modality!r}; "
                "pass the checkpoint trained for that modality"
            )
        expected = (len(MODALITIES[self.modality]) * PAPER_STACK, 84, 84)
        self.inputs = meta.get("policy", {}).get("inputs", "image")
        self.policy = _load_weights_only(path, meta, expected)
        self.history = POLICY_INPUTS[self.inputs]
        self.policy.set_training_mode(False)
        self.policy.to(self.device)
        self.deterministic = deterministic
        self._resolution = resolution
        #: observations per network call (padded): actions depend on it in the last float bits,
        #: so the bench keeps :data:`CHUNK`; a lone episode may use 1 and run 8x less network.
        if chunk is not None and (isinstance(chunk, bool) or not float(chunk).is_integer()):
            raise CheckpointError(f"chunk={chunk!r}: expected a whole number of observations per network call "
                                  f"(default {CHUNK}), not a fraction")
        self.chunk = CHUNK if chunk is None else int(chunk)
        if self.chunk < 1:
            raise CheckpointError(f"chunk={chunk!r}: expected a positive number of observations per network call")
        self._slots: list[_Slot] = []
        self.reset_batch([0])

    def reset(self, seed: int) -> None:
        self.reset_batch([seed])

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        return self.act_batch([observation], [info])[0]

    def reset_batch(self, seeds: list[int]) -> None:
        """Start ``len(seeds)`` episodes in lockstep, one per slot (``ex2-bench --batch``)."""
        self._slots = [_Slot(np.random.default_rng(seed)) for seed in seeds]

    def act_batch(self, observations: list[dict[str, np.ndarray]], infos: list[dict[str, Any]]) -> list[int]:
        """One action per slot; the network runs on chunks of :data:`CHUNK` observations
        (padded), so an episode's actions do not depend on how many episodes share a batch."""
        import torch

        if len(observations) != len(self._slots):
            raise ValueError(f"act_batch got {len(observations)} observations for {len(self._slots)} episodes "
                             "started by reset_batch")
        images, states = [], []
        for slot, obs, info in zip(self._slots, observations, infos):
            if slot.stack is None:
                h, w = obs["rgb"].shape[:2]
                slot.stack = FrameStack(h, w, modality=self.modality)
                images.append(slot.stack.reset(obs))
                states.append(policy_state(None, False, max(self.history, 1)))
            else:
                images.append(slot.stack.step(obs))
                states.append(policy_state(slot.previous, bool(info.get("collision", False)), max(self.history, 1)))
        probs = np.empty((len(images), 3), dtype=np.float64)
        with torch.no_grad():
            chunk = self.chunk
            for s in range(0, len(images), chunk):
                n = min(chunk, len(images) - s)
                img = np.zeros((chunk, *images[0].shape), dtype=np.uint8)
                img[:n] = images[s:s + n]
                obs_t: Any = torch.as_tensor(img).to(self.device)
                if self.history:
                    st = np.zeros((chunk, state_size(self.history)), dtype=np.float32)
                    st[:n] = states[s:s + n]
                    obs_t = {"image": obs_t, "state": torch.as_tensor(st).to(self.device)}
                dist = self.policy.get_distribution(obs_t)
                probs[s:s + n] = dist.distribution.probs[:n].cpu().numpy()
        actions = []
        for slot, p in zip(self._slots, probs):
            a = int(np.argmax(p)) if self.deterministic else int(slot.rng.choice(3, p=p / p.sum()))
            slot.previous = (slot.previous + [a])[-max(self.history, 1):]
            actions.append(a)
        return actions


#: The policy network always runs on this many observations at once (padded with zeros), so
#: that its float results, and the sampled actions, are the same whatever the batch size.
CHUNK = 8


class _Slot:
    """One episode's state in :class:`PolicyAgent`: frame stack, generator, last actions."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.stack: FrameStack | None = None
        self.previous: list[int] = []


class _NoOptimizer:
    """Stands in for stable-baselines3's Adam when a policy is built for inference only: SB3
    builds an optimiser with every policy, and building Adam imports ``torch._dynamo`` (about
    1.7 s a process) for state that acting never uses."""

    def __init__(self, params: Any, lr: float = 0.0, **kwargs: Any) -> None:
        del params, lr, kwargs


def _load_weights_only(path: Path, meta: dict[str, Any], image_shape: tuple[int, ...]):  # type: ignore[no-untyped-def]
    """Rebuild a version-2 policy from its metadata and load its weights without unpickling code."""
    import torch
    from gymnasium import spaces
    from stable_baselines3.common.policies import ActorCriticCnnPolicy, MultiInputActorCriticPolicy

    policy_meta = PolicySection.model_validate(meta.get("policy", {})).model_dump()
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    if meta.get("sha256") != digest:
        raise CheckpointError(f"{path}: SHA-256 {digest[:16]}... does not match its metadata's "
                              f"{str(meta.get('sha256'))[:16]}...; the weights were changed or belong to another "
                              "checkpoint: export them again with ex2-train --export")
    kwargs = {**(policy_meta.get("kwargs") or {}), "optimizer_class": _NoOptimizer}
    image = spaces.Box(0, 255, image_shape, np.uint8)
    try:
        if policy_meta["inputs"] == "image":
            policy = ActorCriticCnnPolicy(image, spaces.Discrete(3), lambda _: 0.0, **kwargs)
        else:
            size = state_size(POLICY_INPUTS[policy_meta["inputs"]])
            obs_space = spaces.Dict({"image": image, "state": spaces.Box(0.0, 1.0, (size,), np.float32)})
            policy = MultiInputActorCriticPolicy(obs_space, spaces.Discrete(3), lambda _: 0.0, **kwargs)
        state = torch.load(path, map_location="cpu", weights_only=True)
        policy.load_state_dict(state)
    except Exception as exc:  # torch raises many types for a bad or mismatched file
        raise CheckpointError(f"{path}: cannot load the policy weights ({type(exc).__name__}: {exc}); "
                              "pass a checkpoint written by ex2-train --export") from None
    return policy


def convert_v1(path: Path) -> Path:
    """Write a version-1 checkpoint (``NAME.zip``, stable-baselines3's ``policy.save``) as
    version 2 (``NAME.pt`` and its metadata), the same weights. Loading the zip unpickles: run
    this only on files you trust (the project's own first checkpoints were converted so)."""
    import torch
    from stable_baselines3.common.policies import ActorCriticCnnPolicy

    meta = json.loads(path.with_suffix(".json").read_text())
    if meta.get("format") != CHECKPOINT_FORMAT or meta.get("version") != 1:
        raise CheckpointError(f"{path.with_suffix('.json')}: not a version-1 {CHECKPOINT_FORMAT} checkpoint")
    policy = ActorCriticCnnPolicy.load(str(path), device="cpu")
    out = path.with_suffix(".pt")
    torch.save(policy.state_dict(), out)
    meta.update({"version": CHECKPOINT_VERSION, "recipe": "v1",
                 "policy": {"inputs": "image", "kwargs": {"normalize_images": True}},
                 "sha256": hashlib.sha256(out.read_bytes()).hexdigest(),
                 "converted_from": f"{path.name} (stable-baselines3 policy.save), python -m baselines.policy convert"})
    path.with_suffix(".json").write_text(json.dumps(meta, indent=1) + "\n")
    return out


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) < 2 or args[0] != "convert":
        print("usage: python -m baselines.policy convert OLD.zip [...]   (version 1 -> 2, for files you trust)",
              file=sys.stderr)
        return 2
    for name in args[1:]:
        print(f"wrote {convert_v1(Path(name))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
