"""Table II from episode records: each speaker policy is a filter over the recorded decisions.

A version-2 record of a run with a captioner holds, at every decision, the speaker's signals
and one caption of the view (``ex2_gym.evaluation.records``). :func:`speech_of` re-applies a policy
to a record: the decisions where it speaks, with their captions (an empty caption says
nothing and is dropped), become the episode's speech, scored by
:mod:`ex2_gym.metrics.captions` (coverage, precision, F1, diversity between consecutive
captions *that the policy let through*, loquacity) and, from version-4 records, by
:mod:`ex2_gym.metrics.house` (Table III: how much of the house the speech told about).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

from ex2_gym.metrics.captions import Caption, CaptionScoring, EpisodeSpeech, episode_values, score_episodes
from ex2_gym.metrics.stats import Summary, mean_ci95
from ex2_gym.speaker import SpeakerPolicy, paper_scale, signals_of, speaking_steps, table_policies


class SpeechRecordError(ValueError):
    """Records that cannot give Table II (navigation-only, or without captions)."""


def policy_key(policy: SpeakerPolicy) -> str:
    """``object>1``, ``depth>0.25``, ``curiosity>0.85``: a column of Table II."""
    return f"{policy.name}>{policy.threshold:g}"


def check_captioned(records: Sequence[dict[str, Any]], source: str) -> None:
    for r in records:
        if r.get("version", 1) < 2 or r.get("captioner") is None:
            raise SpeechRecordError(f"{source}: episode {r.get('episode')!r} has no captions (a navigation-only "
                                    "record); rerun ex2-bench with --captioner into a new --out folder")


def speech_of(record: dict[str, Any], policy: SpeakerPolicy, scale: float | None = None) -> EpisodeSpeech:
    """The captions ``policy`` lets through in ``record``."""
    decisions = record["decisions"]
    signals = [signals_of(d["step"], d["objects"], d["depth"], record["surprisal"], scale) for d in decisions]
    captions = [Caption(d["step"], d["text"], dict(d["category_fractions"]),
                        None if d.get("instances") is None else tuple(tuple(x) for x in d["instances"]), d.get("room"))
                for d in (decisions[i] for i in speaking_steps(policy, signals)) if d["text"].strip()]
    return EpisodeSpeech(record["episode"], tuple(captions), record.get("house"))


class SpeechColumn(NamedTuple):
    """One speaker column of Tables II and III: the episodes' speech, every measure per episode
    (in the records' order) and its summary over the episodes."""

    speech: list[EpisodeSpeech]
    values: dict[str, list[float | None]]
    summary: dict[str, Summary]


def table_two(records: Sequence[dict[str, Any]], scoring: CaptionScoring = CaptionScoring(),
              policies: Sequence[SpeakerPolicy] | None = None) -> dict[str, SpeechColumn]:
    """Per policy column (:func:`policy_key`): the episodes' speech, and every caption measure
    (Cov, P, F1 per threshold, div, loquacity) and, from version-4 records, Table III's house
    measures (:mod:`ex2_gym.metrics.house`), per episode and summarised (mean, 95 % interval)."""
    from ex2_gym.metrics.house import house_columns
    from ex2_gym.metrics.language import WordVectors

    check_captioned(records, "records")
    scale = paper_scale()
    vectors = WordVectors.glove()
    out = {}
    for policy in policies or table_policies():
        speech = [speech_of(r, policy, scale) for r in records]
        values = episode_values(score_episodes(speech, scoring, vectors), scoring) | house_columns(speech, vectors)
        out[policy_key(policy)] = SpeechColumn(speech, values, {k: mean_ci95(v) for k, v in values.items()})
    return out


__all__ = ["SpeechColumn", "SpeechRecordError", "check_captioned", "policy_key", "speech_of", "table_two"]
