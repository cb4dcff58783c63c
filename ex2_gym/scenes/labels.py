"""Raw object names -> mpcat40: the rule set that every loader of named objects uses.

Datasets label objects with free text (HM3D's ``"kitchen cabinet"``, Replica's
``"tv-screen"``, ScanNet's ``"office chair"``, a Blender export's ``"Couch.001"``, ProcTHOR's
``"ArmChair"``). :class:`LabelMap` maps such a name to one mpcat40 index by these rules, in
order; the first that matches wins:

1. the user's mapping file (:func:`read_mapping`), on the normalised name;
1b. the dataset's own table, where the loader has one (:meth:`LabelMap.with_table`: HM3D's
   ``hm3dsem_category_mappings.tsv``, which maps the annotators' typos too);
2. the literal labels ``unlabeled`` / ``unknown`` / ``void`` / an empty name -> ``unlabeled``;
3. the name *is* an mpcat40 name (``"chest of drawers"``, ``"tv_monitor"``, ``"objects"``);
4. the name is in :data:`SYNONYMS` (``couch -> sofa``, ``lamp -> lighting``,
   ``painting -> picture``, ``dresser -> chest_of_drawers``, ...);
5. rules 3-4 on the singular (``"chairs" -> "chair"``, ``"shelves" -> "shelf"``);
6. rules 3-5 on each word, from the last to the first (English puts the head noun last:
   ``"kitchen cabinet" -> cabinet``, ``"coffee table" -> table``, ``"table lamp" -> lighting``);
7. otherwise ``misc``; the loaders count such names and ``ex2-scene info`` lists them.

Normalising: camelCase is split (``ArmChair`` -> ``arm chair``), ``_ - . /`` become spaces,
numbering (``chair.001``, ``chair_2``, ``Chair 3``) and other non-letters are dropped, and the
result is lower-cased.
"""

from __future__ import annotations

import csv
import json
import re
from collections import Counter
from pathlib import Path
from typing import Final

from ex2_gym.taxonomy import CATEGORY_INDEX, MPCAT40

UNLABELED: Final[int] = CATEGORY_INDEX["unlabeled"]
MISC: Final[int] = CATEGORY_INDEX["misc"]

#: Synonyms of the mpcat40 names, after normalising (see the module docstring).
SYNONYMS: Final[dict[str, str]] = {
    **dict.fromkeys(("couch", "sectional", "loveseat", "settee", "futon", "sofa bed", "divan"), "sofa"),
    **dict.fromkeys(("armchair", "arm chair", "office chair", "recliner", "rocking chair", "sofa chair",
                     "high chair", "swivel chair", "dining chair", "folding chair"), "chair"),
    **dict.fromkeys(("lamp", "light", "lights", "chandelier", "sconce", "light fixture", "bulb", "lantern",
                     "floor lamp", "desk lamp", "table lamp", "ceiling light", "ceiling lamp",
                     "pendant light", "spotlight", "light bulb", "lamp shade", "lampshade"), "lighting"),
    **dict.fromkeys(("painting", "photo", "photograph", "poster", "artwork", "art", "wall art",
                     "wall decor", "portrait", "canvas", "frame", "picture frame", "photo frame",
                     "wall hanging", "map", "calendar"), "picture"),
    **dict.fromkeys(("dresser", "chest", "drawers", "drawer", "commode", "bureau", "nightstand",
                     "night stand", "bedside table", "chest of drawer"), "chest_of_drawers"),
    **dict.fromkeys(("desk", "dining table", "coffee table", "side table", "end table", "counter table",
                     "kitchen table", "nesting table", "console table", "work table", "tables"), "table"),
    **dict.fromkeys(("pillow", "throw pillow", "cushions", "pillows", "seat cushion"), "cushion"),
    **dict.fromkeys(("tv", "television", "monitor", "screen", "computer monitor", "tv screen", "display",
                     "flat screen", "projector screen"), "tv_monitor"),
    **dict.fromkeys(("houseplant", "house plant", "flower", "flowers", "potted plant", "tree", "bush",
                     "flower pot", "flowerpot", "plant pot", "plants"), "plant"),
    **dict.fromkeys(("basin", "washbasin", "wash basin", "kitchen sink", "bathroom sink"), "sink"),
    **dict.fromkeys(("wc", "toilet bowl", "urinal"), "toilet"),
    **dict.fromkeys(("ottoman", "footstool", "foot stool", "bar stool", "pouf", "footrest", "step stool"),
                    "stool"),
    **dict.fromkeys(("hand towel", "bath towel", "towels", "tea towel", "bathrobe"), "towel"),
    **dict.fromkeys(("shower head", "showerhead", "shower stall", "shower cabin", "shower door",
                     "shower wall", "shower floor", "shower glass"), "shower"),
    **dict.fromkeys(("tub", "bath", "bath tub", "jacuzzi"), "bathtub"),
    **dict.fromkeys(("countertop", "counter top", "kitchen counter", "kitchen island", "island",
                     "worktop", "bar counter", "bathroom counter"), "counter"),
    **dict.fromkeys(("hearth", "fire place", "mantel", "fireplace mantel"), "fireplace"),
    **dict.fromkeys(("pillar", "pole"), "column"),
    **dict.fromkeys(("beams", "rafter"), "beam"),
    **dict.fromkeys(("banister", "handrail", "hand rail", "rail", "balustrade", "stair rail"), "railing"),
    **dict.fromkeys(("shelf", "shelves", "bookshelf", "bookcase", "book shelf", "rack", "shelving unit",
                     "wall shelf", "shoe rack", "wine rack", "display case"), "shelving"),
    **dict.fromkeys(("blind", "window blind", "window blinds", "roller blind", "shade", "window shade",
                     "shutter", "shutters", "venetian blind"), "blinds"),
    **dict.fromkeys(("curtains", "drape", "drapes", "shower curtain", "curtain rod", "valance"), "curtain"),
    **dict.fromkeys(("doorway", "doorframe", "door frame", "sliding door", "garage door", "doors",
                     "door way", "archway"), "door"),
    **dict.fromkeys(("windowpane", "window pane", "window frame", "skylight", "windows", "window sill",
                     "windowsill"), "window"),
    **dict.fromkeys(("walls", "wall panel", "partition"), "wall"),
    **dict.fromkeys(("rug", "carpet", "mat", "floor mat", "doormat", "ground", "flooring"), "floor"),
    **dict.fromkeys(("ceilings", "roof"), "ceiling"),
    **dict.fromkeys(("stair", "staircase", "steps", "step", "stairway", "stairwell"), "stairs"),
    **dict.fromkeys(("cupboard", "wardrobe", "closet", "kitchen cabinet", "filing cabinet", "cabinetry",
                     "vanity", "sideboard", "locker", "cabinets", "kitchen cabinets", "file cabinet",
                     "medicine cabinet", "armoire", "buffet", "credenza"), "cabinet"),
    **dict.fromkeys(("bunk bed", "crib", "cot", "double bed", "single bed", "mattress", "bed frame"), "bed"),
    **dict.fromkeys(("treadmill", "exercise bike", "dumbbell", "dumbbells", "weights",
                     "exercise machine", "elliptical", "rowing machine", "weight bench", "yoga mat",
                     "exercise ball", "punching bag"), "gym_equipment"),
    **dict.fromkeys(("bench", "pew", "seat", "bleachers"), "seating"),
    **dict.fromkeys(("board", "whiteboard", "blackboard", "chalkboard", "bulletin board", "panel",
                     "notice board", "cork board"), "board_panel"),
    **dict.fromkeys(("tv stand", "stand", "entertainment center", "coat rack", "coat stand", "hat stand",
                     "media console", "cart", "trolley", "crate", "dog bed", "pet bed"), "furniture"),
    **dict.fromkeys(("appliance", "refrigerator", "fridge", "freezer", "oven", "stove", "cooktop",
                     "microwave", "dishwasher", "washing machine", "washer", "dryer", "clothes dryer",
                     "toaster", "coffee machine", "coffee maker", "range hood", "radiator", "heater",
                     "air conditioner", "fan", "ceiling fan", "vacuum cleaner", "vacuum", "water heater",
                     "boiler", "printer", "extractor hood", "stove burner"), "appliances"),
    **dict.fromkeys(("clothing", "shirt", "jacket", "coat", "dress", "boots", "boot", "shoes", "shoe",
                     "cloth", "hat", "pants", "sweater", "scarf"), "clothes"),
    **dict.fromkeys(("object", "book", "books", "bottle", "box", "bowl", "cup", "mug", "vase", "basket",
                     "bag", "backpack", "laptop", "computer", "keyboard", "mouse", "phone", "cell phone",
                     "telephone", "clock", "alarm clock", "toy", "teddy bear", "decoration", "decor", "statue",
                     "sculpture", "figurine", "candle", "plate", "pot", "pan", "trash can", "garbage can",
                     "trash bin", "bin", "wastebasket", "garbage bag", "container", "jar", "tray", "remote",
                     "remote control", "pen", "pencil", "paper", "newspaper", "magazine", "tissue box",
                     "soap", "soap bottle", "soap bar", "dispenser", "faucet", "tap", "knife", "fork",
                     "spoon", "ladle", "spatula", "kettle", "apple", "tomato", "potato", "egg", "bread",
                     "lettuce", "fruit", "food", "bottle of wine", "wine bottle", "glass", "sponge",
                     "dish sponge", "toilet paper", "paper towel", "plunger", "scrub brush", "brush",
                     "watch", "key chain", "keychain", "credit card", "cd", "tennis racket", "baseball bat",
                     "basketball", "ball", "safe", "laundry hamper", "hamper", "watering can", "towel holder",
                     "toilet paper hanger", "light switch", "switch", "outlet", "desktop", "salt shaker",
                     "pepper shaker", "aluminum foil", "tabletop decor", "room decor", "ornament",
                     "stuff", "things", "item", "items", "speaker", "router", "thermostat", "smoke detector",
                     "vent", "tissue", "tablet", "headphones", "umbrella", "suitcase", "luggage"), "objects"),
}

_LITERAL_UNLABELED: Final[frozenset[str]] = frozenset({"", "unlabeled", "unlabelled", "unknown", "void",
                                                       "none", "null", "undefined"})
_CAMEL = re.compile(r"(?<=[a-z0-9])(?=[A-Z])|(?<=[A-Z])(?=[A-Z][a-z])")
_SEPARATORS = re.compile(r"[_\-./\\:|,;()\[\]]+")
_NON_LETTERS = re.compile(r"[^a-z ]+")
_MPCAT40_BY_PHRASE: Final[dict[str, int]] = {name.replace("_", " "): i for i, name in enumerate(MPCAT40)}


def normalise(name: str) -> str:
    """The normalised form of a raw name (see the module docstring)."""
    s = _CAMEL.sub(" ", name.strip())
    s = _SEPARATORS.sub(" ", s).lower()
    s = _NON_LETTERS.sub(" ", s)
    return " ".join(s.split())


def _singular(word: str) -> str:
    for suffix, repl in (("ies", "y"), ("ves", "f"), ("sses", "ss"), ("shes", "sh"), ("ches", "ch"),
                         ("xes", "x"), ("s", "")):
        if word.endswith(suffix) and len(word) > len(suffix) + 2 and not word.endswith("ss"):
            return word[: -len(suffix)] + repl
    return word


def _lookup(phrase: str) -> int | None:
    for candidate in (phrase, " ".join(_singular(w) for w in phrase.split())):
        if candidate in _MPCAT40_BY_PHRASE:
            return _MPCAT40_BY_PHRASE[candidate]
        if candidate in SYNONYMS:
            return CATEGORY_INDEX[SYNONYMS[candidate]]
    return None


class LabelMap:
    """Maps raw names to mpcat40 indices and counts the names that fell through to ``misc``."""

    def __init__(self, mapping: dict[str, str] | None = None) -> None:
        self.mapping = {normalise(k): CATEGORY_INDEX[v] for k, v in (mapping or {}).items()}
        self.table: dict[str, int] = {}
        self.misc: Counter[str] = Counter()

    def with_table(self, table: dict[str, str]) -> LabelMap:
        """Consult a dataset's own raw name -> mpcat40 name table after the user's mapping and
        before the rules (rule 1b); returns ``self``."""
        for raw, name in table.items():
            self.table.setdefault(normalise(raw), CATEGORY_INDEX[name])
        return self

    def category(self, raw: str) -> int:
        """The mpcat40 index of ``raw`` (rules 1-7 of the module docstring)."""
        phrase = normalise(raw)
        if phrase in self.mapping:
            return self.mapping[phrase]
        if phrase in self.table:
            return self.table[phrase]
        if phrase in _LITERAL_UNLABELED:
            return UNLABELED
        found = _lookup(phrase)
        if found is None:
            for word in reversed(phrase.split()):
                found = _lookup(word)
                if found is not None:
                    break
        if found is None:
            self.misc[raw] += 1
            return MISC
        return found


def read_mapping(path: str | Path) -> dict[str, str]:
    """Read a user mapping file: a JSON object ``{"raw name": "mpcat40 name"}``, or a CSV/TSV file
    of two columns ``raw name, mpcat40 name`` (a header row ``name,category`` is skipped).

    Raises ``ValueError`` naming the file and the entry when a value is not an mpcat40 name."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"mapping file {path}: not found; pass a JSON object or a two-column CSV/TSV file")
    text = path.read_text(encoding="utf-8")
    rows: list[tuple[str, str]]
    if path.suffix.lower() == ".json":
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"mapping file {path}: not valid JSON ({exc})") from None
        if not isinstance(doc, dict) or not all(isinstance(v, str) for v in doc.values()):
            raise ValueError(f"mapping file {path}: expected a JSON object of raw name -> mpcat40 name strings")
        rows = list(doc.items())
    else:
        dialect = "excel-tab" if "\t" in text else "excel"
        rows = []
        for n, row in enumerate(csv.reader(text.splitlines(), dialect=dialect), 1):
            if not row or row[0].startswith("#"):
                continue
            if len(row) != 2:
                raise ValueError(f"mapping file {path}, line {n}: expected 2 columns (raw name, mpcat40 name), "
                                 f"got {len(row)}")
            if n == 1 and row[1].strip().lower() in ("category", "mpcat40", "mpcat40 name"):
                continue
            rows.append((row[0].strip(), row[1].strip()))
    for raw, cat in rows:
        if cat not in CATEGORY_INDEX:
            raise ValueError(f"mapping file {path}: {raw!r} maps to {cat!r}, which is not an mpcat40 name; "
                             f"expected one of: {', '.join(MPCAT40)}")
    return dict(rows)
