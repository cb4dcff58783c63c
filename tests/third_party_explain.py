"""Third-party plugins, written only to ex2-gym's documented protocols (``ex2_gym.agents``,
``ex2_gym.captioning``) and importing nothing of ``baselines``: a captioner that names every
speaker category, one that names what a room of the type it guesses usually holds, and an agent
that stays in its start room (issue 42: Table III ranks each below the honest pairing).
``tests/test_house_scores.py`` runs them with ``ex2-bench``."""

from __future__ import annotations

import math

import numpy as np

from ex2_gym.taxonomy import CATEGORY_INDEX, SPEAKER_CATEGORIES

FORWARD, LEFT, RIGHT = 0, 1, 2


class EveryCategory:
    """Names all 15 speaker categories in every caption, whatever is in view."""

    resolution = (32, 32)

    def describe(self, views):  # type: ignore[no-untyped-def]
        text = "a " + ", a ".join(c.replace("_", " ") for c in SPEAKER_CATEGORIES)
        return [text] * len(views)


def make_every_category():
    return EveryCategory()


#: What a room of each type usually holds, and the objects that give the type away.
USUAL = {"bedroom": ("bed", "chest_of_drawers", "cushion", "picture"),
         "bathroom": ("toilet", "sink", "bathtub", "towel"),
         "living room": ("sofa", "tv_monitor", "cushion", "plant"),
         "dining room": ("table", "chair", "picture", "cabinet")}
CUES = {"bed": "bedroom", "chest_of_drawers": "bedroom", "toilet": "bathroom", "bathtub": "bathroom",
        "sink": "bathroom", "towel": "bathroom", "sofa": "living room", "tv_monitor": "living room",
        "table": "dining room", "chair": "dining room"}


class RoomPrior:
    """Guesses the room type from the largest cue object in the true semantic view, then names
    what such a room usually holds, not what is in view."""

    resolution = (64, 64)
    privileged = True

    def describe(self, views):  # type: ignore[no-untyped-def]
        out = []
        for v in views:
            counts = np.bincount(v.semantic.ravel(), minlength=64)
            cues = sorted(CUES, key=lambda c: -counts[CATEGORY_INDEX[c]])
            room = CUES[cues[0]] if counts[CATEGORY_INDEX[cues[0]]] > 0 else "living room"
            things = [t.replace("_", " ") for t in USUAL[room]]
            out.append(f"a {room} with a {things[0]}, a {things[1]}, a {things[2]} and a {things[3]}")
        return out


def make_room_prior():
    return RoomPrior()


class OneRoom:
    """A bump-and-turn walk tethered to its start: beyond ``radius`` metres (odometry) it turns
    back toward the start, so it never leaves the room it starts in (for rooms that large)."""

    def __init__(self, radius=1.5):
        self.radius = radius

    def reset(self, seed):
        self.rng = np.random.default_rng(seed)
        self.start = None
        self.turning = 0

    def act(self, observation, info):
        x, y, yaw = (float(v) for v in info["pose"])
        if self.start is None:
            self.start = (x, y)
        if self.turning:
            self.turning -= 1
            return LEFT
        dx, dy = self.start[0] - x, self.start[1] - y
        if math.hypot(dx, dy) > self.radius:
            off = (math.atan2(dy, dx) - yaw + math.pi) % (2 * math.pi) - math.pi
            if abs(off) > math.radians(20):
                return LEFT if off > 0 else RIGHT
        if info["collision"]:
            self.turning = int(self.rng.integers(1, 8))
            return LEFT
        return FORWARD


def make_one_room(radius=1.5):
    return OneRoom(float(radius))
