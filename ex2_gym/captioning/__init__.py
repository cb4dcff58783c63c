"""The captioner protocol: what ``ex2-bench --captioner`` drives (eX², Section III-C).

A captioner module exposes ``make_captioner(**options) -> Captioner``; ``--captioner`` names
the module (``baselines.captioners.oracle``) or a factory in it (``my_pkg.cap:make_small``).
A captioner says which view it wants and describes a batch of them::

    class MyCaptioner:
        resolution = (224, 224)   # (width, height) of the views it is given
        uses_depth = False        # also give it View.depth
        privileged = False        # also give it the true semantic view (oracles only)

        def describe(self, views: list[View]) -> list[str]: ...

A captioner may also declare ``provenance``, a small JSON object saying what produced it (its
weights' checksum, training steps, wall time, the command): the bench writes it into the
records' ``captioner`` block, and the leaderboard prints it beside the captioner's Table II
rows. It is the submitter's declaration; a replay does not check it.

The bench renders the caption view at the captioner's resolution at the speaker's decision
points only (the navigation agent keeps its own 84×84 camera), from the agent's pose, and
records each view's category fractions at that resolution for the scorers. A captioner must
return one string per view; an empty string is allowed and means it said nothing. Captioners
that read the semantic ground truth (``privileged = True``) are labelled as oracles wherever
their scores appear.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Final, Protocol, runtime_checkable

import numpy as np

from ex2_gym.plugins import PluginLoadError, call_factory, import_factory, with_default_device


@dataclass(frozen=True)
class View:
    """One view to describe: RGB ``(H, W, 3) uint8``; ``depth`` ``(H, W, 1)`` normalised
    (when the captioner uses depth); ``semantic`` (mpcat40 index) and ``instance`` ``(H, W)
    int32`` only for privileged captioners."""

    rgb: np.ndarray
    depth: np.ndarray | None = None
    semantic: np.ndarray | None = None
    instance: np.ndarray | None = None


@runtime_checkable
class Captioner(Protocol):
    """What ``ex2-bench`` needs of a captioner."""

    resolution: tuple[int, int]

    def describe(self, views: list[View]) -> list[str]:
        """One caption per view."""


class CaptionerError(PluginLoadError):
    """A captioner that cannot be loaded or returned something unusable."""


def load_captioner(spec: str, *, default_device: str | None = None, **options: Any) -> Captioner:
    """Import ``module`` or ``module:factory`` and build the captioner; check its resolution.
    ``default_device`` (``ex2-bench --device``) goes to a factory with a ``device`` parameter."""
    factory = import_factory(spec, "--captioner", "make_captioner",
                             "a captioner module defines make_captioner(**options) returning an object with "
                             "resolution = (width, height) and describe(views) -> list[str]", CaptionerError)
    options = with_default_device(factory, options, default_device)
    captioner = call_factory(factory, spec, "--captioner", "--captioner-option", options, CaptionerError)
    if not isinstance(captioner, Captioner):
        raise CaptionerError(f"--captioner {spec!r}: {factory.__name__}() returned {type(captioner).__name__}, "
                             "which lacks resolution and describe(views)")
    res = captioner.resolution
    if (not isinstance(res, tuple) or len(res) != 2
            or not all(isinstance(v, int) and not isinstance(v, bool) and 8 <= v <= 2048 for v in res)):
        raise CaptionerError(f"--captioner {spec!r}: resolution {res!r} must be a (width, height) tuple of "
                             "integers in 8..2048")
    provenance = getattr(captioner, "provenance", None)
    if provenance is not None:
        import json

        try:
            size = len(json.dumps(provenance, allow_nan=False))
        except (TypeError, ValueError) as exc:
            raise CaptionerError(f"--captioner {spec!r}: provenance is not plain JSON ({exc}); declare a dict of "
                                 "strings, numbers and lists, or leave it out") from None
        if not isinstance(provenance, dict) or size > MAX_PROVENANCE_CHARS:
            raise CaptionerError(f"--captioner {spec!r}: provenance must be a dict of at most "
                                 f"{MAX_PROVENANCE_CHARS:,} characters as JSON (got {type(provenance).__name__}, "
                                 f"{size:,}); declare the checksum, steps, wall time and command only")
    return captioner


#: The largest ``provenance`` a captioner may declare, as JSON (it is written into every record).
MAX_PROVENANCE_CHARS: Final[int] = 4096


def check_captions(spec: str, captions: object, n: int, where: str) -> list[str]:
    """The captions a captioner returned for ``n`` views, validated (``where`` names the
    episode and step for the error)."""
    if not isinstance(captions, (list, tuple)) or len(captions) != n:
        got = f"{len(captions)} items" if isinstance(captions, (list, tuple)) else type(captions).__name__
        raise CaptionerError(f"captioner {spec!r} returned {got} for {n} views at {where}; describe() must "
                             "return one string per view")
    from ex2_gym.metrics.language import MAX_CAPTION_CHARS

    for text in captions:
        if not isinstance(text, str):
            raise CaptionerError(f"captioner {spec!r} returned a {type(text).__name__} ({text!r:.60}) at {where}; "
                                 "captions must be strings (an empty string says nothing)")
        if len(text) > MAX_CAPTION_CHARS:
            raise CaptionerError(f"captioner {spec!r} returned a caption of {len(text):,} characters at {where} "
                                 f"({text[:40]!r}...); a caption has at most {MAX_CAPTION_CHARS:,}")
        try:
            text.encode("utf-8")
        except UnicodeEncodeError:
            raise CaptionerError(f"captioner {spec!r} returned a caption that is not valid Unicode ({text!r:.60}, a "
                                 f"lone surrogate) at {where}; nothing of it was recorded") from None
    return list(captions)


__all__ = ["MAX_PROVENANCE_CHARS", "Captioner", "CaptionerError", "View", "check_captions", "load_captioner"]
