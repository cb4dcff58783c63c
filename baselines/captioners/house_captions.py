"""House captions: reference captions written from what a rendered view truly shows.

The paper trains its captioner on COCO, whose images come with five human captions each;
those cannot be downloaded here, so the captioner of this benchmark learns from captions
written, like COCO's, in several ways for each view, from the houses' semantic annotation
(``GENERATOR_VERSION`` names the rules; a seed makes them deterministic). For one view
(:class:`ViewFacts`, from a :class:`~ex2_gym.sim.renderer.Frame` and its scene):

- **objects**: the instances covering at least :data:`MIN_FRACTION` of the pixels, of the kinds
  that have words (:data:`KIND_WORDS`: the speaker categories and the common contextual
  objects; walls, floors and ceilings are the room, not objects), merged by kind with their
  counts ("two chairs"); a kind's words come from the scene's raw labels, with synonyms
  (sofa / couch, television / tv, dresser / chest of drawers);
- **room**: the room type most of the labelled pixels belong to (through a doorway that is the
  other room, not the agent's);
- **where**: left / in the middle / on the right from the centroid of the kind's pixels, near
  / far from their median depth, a colour word from their median rendered colour;
- **relations** between the two largest kinds: in front of / behind (depth order where their
  columns overlap), next to (similar depth, side by side).

Sentences come from five families (scene first, objects first, spatial, relational, viewer
centred); :func:`references` draws at least :data:`N_REFERENCES` different ones per view, so
that no single template can be copied. Every object noun a reference uses names a kind in
view (:func:`mentioned_kinds` reads them back; tested as a property over random views).
"""

from __future__ import annotations

import colorsys
from dataclasses import dataclass
from typing import Final

import numpy as np

GENERATOR_VERSION: Final[int] = 1
MIN_FRACTION: Final[float] = 0.005
N_REFERENCES: Final[int] = 5

#: kind -> the words for one of it; the first is the plain word. A kind is an mpcat40
#: category, or ``category/raw label`` where the raw label has its own words.
KIND_WORDS: Final[dict[str, tuple[str, ...]]] = {
    "chair": ("chair",), "chair/armchair": ("armchair", "chair"), "chair/office chair": ("office chair", "chair"),
    "sofa": ("sofa", "couch"), "cushion": ("cushion", "pillow"), "cushion/pillow": ("pillow", "cushion"),
    "bed": ("bed",), "table": ("table",), "table/coffee table": ("coffee table", "table"), "table/desk": ("desk",),
    "table/dining table": ("dining table", "table"), "picture": ("picture", "painting"),
    "cabinet": ("cabinet", "cupboard"), "cabinet/kitchen cabinet": ("kitchen cabinet", "cabinet"),
    "cabinet/tv stand": ("tv stand", "cabinet"), "cabinet/vanity": ("vanity", "cabinet"),
    "cabinet/wardrobe": ("wardrobe", "closet"), "chest_of_drawers": ("chest of drawers", "dresser"),
    "chest_of_drawers/dresser": ("dresser", "chest of drawers"),
    "chest_of_drawers/nightstand": ("nightstand", "bedside table"), "plant": ("plant", "potted plant"),
    "sink": ("sink",), "toilet": ("toilet",), "stool": ("stool",), "towel": ("towel",),
    "tv_monitor": ("television", "tv"), "tv_monitor/computer monitor": ("monitor", "computer screen"),
    "bathtub": ("bathtub", "tub"), "window": ("window",), "door": ("door", "doorway"), "curtain": ("curtain",),
    "mirror": ("mirror",), "lighting": ("lamp",), "lighting/ceiling lamp": ("ceiling light", "lamp"),
    "shelving": ("shelf",), "shelving/bookshelf": ("bookshelf", "shelf"), "counter": ("counter",),
    "counter/kitchen island": ("kitchen island", "counter"), "fireplace": ("fireplace",),
    "appliances": ("appliance",), "appliances/refrigerator": ("fridge", "refrigerator"),
    "appliances/stove": ("stove", "oven"), "appliances/washing machine": ("washing machine",),
    "seating": ("bench",), "seating/ottoman": ("ottoman",), "shower": ("shower",), "blinds": ("blinds",),
    "objects/books": ("books",), "objects/vase": ("vase",), "board_panel/whiteboard": ("whiteboard",),
    "gym_equipment/treadmill": ("treadmill",),
}
#: Words that are their own plural ("some books").
_MASS: Final[frozenset[str]] = frozenset({"books", "blinds"})
_PLURAL: Final[dict[str, str]] = {"chest of drawers": "chests of drawers", "shelf": "shelves",
                                  "bookshelf": "bookshelves", "couch": "couches", "bench": "benches"}
ROOM_WORDS: Final[dict[str, tuple[str, ...]]] = {
    "living_room": ("living room", "lounge"), "bedroom": ("bedroom",), "kitchen": ("kitchen",),
    "bathroom": ("bathroom",), "dining_room": ("dining room",), "hallway": ("hallway", "corridor"),
    "office": ("office", "study"),
}
_NUMBERS: Final[tuple[str, ...]] = ("no", "one", "two", "three", "four", "five", "six")
#: (name, hue in degrees or None for greys, saturation, value) anchors for colour words.
_COLOURS: Final[tuple[tuple[str, float | None, float, float], ...]] = (
    ("white", None, 0.0, 0.92), ("grey", None, 0.0, 0.55), ("black", None, 0.0, 0.12),
    ("beige", 40.0, 0.25, 0.8), ("brown", 28.0, 0.6, 0.45), ("red", 0.0, 0.7, 0.7), ("orange", 28.0, 0.8, 0.9),
    ("yellow", 55.0, 0.7, 0.85), ("green", 120.0, 0.5, 0.55), ("blue", 220.0, 0.55, 0.6),
    ("purple", 285.0, 0.45, 0.5), ("pink", 335.0, 0.35, 0.85),
)


@dataclass(frozen=True)
class Thing:
    """One kind of object in view: its words, how many, where, how far, what colour."""

    kind: str
    count: int
    fraction: float  # of the image's pixels
    side: str  # "left", "middle", "right"
    distance: float  # median normalised depth
    colour: str
    columns: tuple[int, int]  # leftmost and rightmost pixel column


@dataclass(frozen=True)
class ViewFacts:
    """What a view shows: the kinds in view (largest first) and the room type."""

    things: tuple[Thing, ...]
    room: str | None  # a key of ROOM_WORDS, or None when no labelled room is in view
    wall_colour: str | None


def kind_of(category: str, raw_label: str) -> str | None:
    """The kind of an instance (``None``: no words for it, e.g. walls)."""
    key = f"{category}/{raw_label.strip().lower()}"
    if key in KIND_WORDS:
        return key
    return category if category in KIND_WORDS else None


def colour_word(rgb: np.ndarray) -> str:
    """The colour word nearest to a median RGB (uint8 triple) in hue, saturation and value."""
    h, s, v = colorsys.rgb_to_hsv(*(np.asarray(rgb, dtype=np.float64) / 255.0))
    best, best_d = "grey", np.inf
    for name, hue, sat, val in _COLOURS:
        if hue is None:
            d = 2.0 * s + abs(v - val)
        else:
            dh = min(abs(h * 360.0 - hue), 360.0 - abs(h * 360.0 - hue)) / 180.0
            d = 2.0 * dh * min(s, sat) + abs(s - sat) + 0.5 * abs(v - val)
        if d < best_d:
            best, best_d = name, d
    return best


def view_facts(rgb: np.ndarray, depth: np.ndarray, category: np.ndarray, instance: np.ndarray,
               scene: object) -> ViewFacts:
    """The facts of a rendered view (``rgb (H, W, 3)``, ``depth (H, W[, 1])`` normalised,
    ``category`` / ``instance (H, W)``) of ``scene`` (a :class:`~ex2_gym.scenes.scene.Scene`)."""
    from ex2_gym.taxonomy import MPCAT40

    depth = depth.reshape(instance.shape)
    h, w = instance.shape
    instances = {i.id: i for i in scene.instances}  # type: ignore[attr-defined]
    rooms = {r.id: r.type for r in scene.rooms}  # type: ignore[attr-defined]
    ids, counts = np.unique(instance, return_counts=True)
    room_pixels: dict[str, int] = {}
    by_kind: dict[str, list[int]] = {}
    wall_ids = []
    for iid, n in zip(ids.tolist(), counts.tolist()):
        inst = instances.get(iid)
        if inst is None:
            continue
        room = rooms.get(inst.room)
        if room in ROOM_WORDS:
            room_pixels[room] = room_pixels.get(room, 0) + n
        if MPCAT40[inst.category] == "wall":
            wall_ids.append(iid)
        kind = kind_of(MPCAT40[inst.category], inst.raw_label)
        if kind is not None and n >= MIN_FRACTION * instance.size:
            by_kind.setdefault(kind, []).append(iid)
    things = []
    for kind, members in by_kind.items():
        mask = np.isin(instance, members)
        rows, cols = np.nonzero(mask)
        cx = cols.mean() / w
        side = "left" if cx < 1 / 3 else "right" if cx > 2 / 3 else "middle"
        things.append(Thing(kind, len(members), float(mask.mean()), side, float(np.median(depth[mask])),
                            colour_word(np.median(rgb[mask], axis=0)), (int(cols.min()), int(cols.max()))))
    things.sort(key=lambda t: (-t.fraction, t.kind))
    room = max(sorted(room_pixels), key=lambda r: room_pixels[r]) if room_pixels else None
    wall_colour = None
    if wall_ids:
        wall = np.isin(instance, wall_ids)
        if wall.mean() > 0.2:
            wall_colour = colour_word(np.median(rgb[wall], axis=0))
    return ViewFacts(tuple(things), room, wall_colour)


def _plural(word: str) -> str:
    if word in _MASS:
        return word
    if word in _PLURAL:
        return _PLURAL[word]
    head, _, last = word.rpartition(" ")
    last = _PLURAL.get(last, last + ("es" if last.endswith(("s", "sh", "ch", "x")) else "s"))
    return f"{head} {last}".strip()


def noun_phrase(thing: Thing, rng: np.random.Generator, colour: bool = False, article: str = "a") -> str:
    """``"a white sofa"``, ``"two chairs"``, ``"some books"``; a synonym drawn with ``rng``."""
    words = KIND_WORDS[thing.kind]
    word = words[int(rng.integers(len(words)))]
    adj = f"{thing.colour} " if colour else ""
    if word in _MASS:
        return f"some {adj}{word}"
    if thing.count == 1:
        if article == "the":
            return f"the {adj}{word}"
        first = (adj or word)[0]
        return ("an " if first in "aeiou" else "a ") + adj + word
    number = _NUMBERS[thing.count] if thing.count < len(_NUMBERS) else "several"
    return f"{number} {adj}{_plural(word)}"


def _room(facts: ViewFacts, rng: np.random.Generator) -> str:
    words = ROOM_WORDS[facts.room] if facts.room else ("room",)
    return words[int(rng.integers(len(words)))]


def _list(phrases: list[str]) -> str:
    return phrases[0] if len(phrases) == 1 else ", ".join(phrases[:-1]) + " and " + phrases[-1]


_SIDE = {"left": "on the left", "middle": "in the middle", "right": "on the right"}


def _relation(a: Thing, b: Thing) -> str | None:
    """How ``a`` stands to ``b`` in the view, from depth order and columns (``None``: unclear)."""
    overlap = min(a.columns[1], b.columns[1]) - max(a.columns[0], b.columns[0])
    narrow = min(a.columns[1] - a.columns[0], b.columns[1] - b.columns[0]) + 1
    if overlap > 0.3 * narrow and abs(a.distance - b.distance) > 0.05:
        return "in front of" if a.distance < b.distance else "behind"
    if abs(a.distance - b.distance) < 0.08 and overlap > -0.15 * narrow - 4:
        return "next to"
    return None


def candidates(facts: ViewFacts, rng: np.random.Generator) -> list[str]:
    """Sentences of every family that the facts support, phrased with ``rng``."""
    out: list[str] = []
    things = list(facts.things[:3])
    room = _room(facts, rng)
    if not things:
        wall = f"{facts.wall_colour} wall" if facts.wall_colour else "wall"
        article = "an" if wall[0] in "aeiou" else "a"
        out += [f"{article} {wall} in the {room}", f"a close view of {article} {wall}",
                f"a bare {wall} of the {room}", f"looking at {article} {wall}",
                f"facing {article} {wall} in the {room}", f"nothing but {article} {wall} in view", f"a plain {wall}"]
        return out
    nps = [noun_phrase(t, rng, colour=bool(rng.random() < 0.4)) for t in things]
    plain = [noun_phrase(t, rng) for t in things]
    # scene first
    out += [f"a {room} with {_list(nps)}", f"this {room} has {_list(plain)}",
            f"inside a {room} there {'is' if things[0].count == 1 else 'are'} {_list(nps)}"]
    # objects first
    out += [f"{_list(plain)} in a {room}", f"{_list(nps)} in the {room}"]
    # spatial
    spatial = [f"{p} {_SIDE[t.side]}" for p, t in zip(nps, things)]
    out += [_list(spatial), f"a {room} with {_list(spatial)}"]
    near = [t for t in things if t.distance < 0.2]
    far = [t for t in things if t.distance > 0.45]
    if near:
        out.append(f"{noun_phrase(near[0], rng)} close to the camera")
    if far:
        out.append(f"{noun_phrase(far[0], rng)} in the back of the {room}")
    # relational
    if len(things) >= 2:
        rel = _relation(things[0], things[1])
        if rel:
            out += [f"{nps[0]} {rel} {plain[1]}", f"a {room} with {plain[0]} {rel} {plain[1]}"]
    # viewer centred
    out += [f"looking at {plain[0]}" + (" up close" if things[0].distance < 0.2 else ""),
            f"you can see {_list(plain)}", f"the camera faces {nps[0]} {_SIDE[things[0].side]}"]
    return out


def references(facts: ViewFacts, seed: int, n: int = N_REFERENCES) -> list[str]:
    """At least ``n`` different reference captions of a view, deterministic in ``seed``."""
    rng = np.random.default_rng(seed)
    pool: list[str] = []
    for _ in range(4):  # re-phrase (other synonyms, colours) until there are enough different ones
        for s in candidates(facts, rng):
            if s not in pool:
                pool.append(s)
        if len(pool) >= 2 * n:
            break
    order = rng.permutation(len(pool))
    return [pool[i] for i in order[:max(n, min(len(pool), n + 2))]]


def vocabulary_of_kinds() -> dict[str, set[str]]:
    """Each object word (singular and plural) -> the kinds it can name."""
    out: dict[str, set[str]] = {}
    for kind, words in KIND_WORDS.items():
        for w in words:
            for form in (w, _plural(w)):
                out.setdefault(form, set()).add(kind)
    return out


def mentioned_kinds(caption: str) -> list[set[str]]:
    """The object words of a caption (longest match first), each as the kinds it may name;
    punctuation is no part of a word ("a chair, a sofa and a bed." names three objects)."""
    import re

    vocab = vocabulary_of_kinds()
    words = re.findall(r"[a-z0-9]+(?:[-'][a-z0-9]+)*", caption.lower())
    found, i = [], 0
    while i < len(words):
        for size in (3, 2, 1):
            phrase = " ".join(words[i:i + size])
            if phrase in vocab:
                found.append(vocab[phrase])
                i += size
                break
        else:
            i += 1
    return found


__all__ = ["GENERATOR_VERSION", "KIND_WORDS", "ROOM_WORDS", "Thing", "ViewFacts", "candidates", "colour_word",
           "kind_of", "mentioned_kinds", "references", "view_facts"]
