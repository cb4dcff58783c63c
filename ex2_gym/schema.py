"""One validation layer for every file format ex2-gym reads (pydantic v2).

Each reader declares its document as a :class:`Document` model beside the code that reads it
(an episode set in ``evaluation/episodes.py``, an episode record in ``evaluation/records.py``, a
submission in ``evaluation/submission.py``, speech records in ``metrics/speech_records.py``, checkpoint
manifests in ``baselines``) and checks a parsed document with :func:`validate`. The models are
strict: an integer field refuses ``1.7``, ``"40"`` and ``true``; numbers are finite; ranges and
lengths are part of the field types below. An error is one line that names the file, the path
of the field (``episodes[3].seed``), its value and what is expected, then the fix, and is
raised as the reader's own error class, never as pydantic's.

What a document must agree with outside itself (a checksum, the episode set a submission names,
a replay) stays in the reader, after :func:`validate`.

A Python API's keyword arguments (the env's) are checked the same way: an :class:`Arguments`
model and :func:`check_arguments`, whose error is ``<key>=<value>: expected <what>``.
"""

from __future__ import annotations

import json
from typing import Annotated, Any, Final, TypeVar

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError

__all__ = [
    "Arguments",
    "Count",
    "Document",
    "Finite",
    "Fraction",
    "NonEmptyStr",
    "NonNegative",
    "Positive",
    "Text",
    "as_tuple",
    "check_arguments",
    "from_numpy",
    "json_type",
    "load_weights",
    "one_of",
    "parse_json",
    "validate",
]

#: The deepest JSON nesting a reader accepts (every format nests at most 5 levels).
MAX_DEPTH: Final[int] = 64

Finite = Annotated[float, Field(allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Fraction = Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)]
Count = Annotated[int, Field(ge=0)]
Positive = Annotated[int, Field(ge=1)]
NonEmptyStr = Annotated[str, Field(min_length=1)]


def _unicode(text: str) -> str:
    """``text`` if it is valid Unicode (JSON's ``\\ud800`` escapes can make lone surrogates)."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError as exc:
        raise ValueError(f"a lone surrogate {text[exc.start]!r} at character {exc.start} is not valid "
                         "Unicode") from None
    return text


#: A string that is valid Unicode (no lone surrogates), as every text a scorer reads must be.
Text = Annotated[str, AfterValidator(_unicode)]


def one_of(choices: Any) -> AfterValidator:
    """A field validator for a string that must be one of ``choices`` (named in the error)."""

    def check(value: str) -> str:
        if value not in choices:
            raise ValueError(f"expected one of {', '.join(map(repr, choices))}")
        return value

    return AfterValidator(check)


class Document(BaseModel):
    """A part of a file format: strict types, finite numbers, unknown fields kept (a newer
    writer may add fields; what is scored is only what a model names)."""

    model_config = ConfigDict(strict=True, extra="allow", allow_inf_nan=False, frozen=True)


def as_tuple(value: Any) -> Any:
    """A JSON pair or triple ``[a, b, ...]`` read as the tuple a field declares (a strict
    :class:`Document` takes no list for a tuple); use as ``BeforeValidator(as_tuple)``."""
    return tuple(value) if isinstance(value, list) else value


def from_numpy(value: Any) -> Any:
    """A numpy scalar as the Python value it holds (``np.float32(90)`` -> ``90.0``), else
    ``value``; use as ``BeforeValidator(from_numpy)`` on an argument a caller may compute with
    numpy (a strict field refuses numpy's scalar types)."""
    import numpy as np

    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    return value


class Arguments(BaseModel):
    """The keyword arguments of a Python API (the env's), checked as strictly as a file: no
    ``True`` for a number, no ``2.5`` for an integer, no NaN; unknown keys refused. Each field's
    ``description`` says what it expects, in the words of :func:`check_arguments`' errors."""

    model_config = ConfigDict(strict=True, extra="forbid", allow_inf_nan=False, frozen=True)


M = TypeVar("M", bound=BaseModel)
A = TypeVar("A", bound=Arguments)


def check_arguments(model: type[A], values: dict[str, Any]) -> A:
    """``values`` checked against ``model``; raises ``ValueError("<key>=<value>: expected
    <what>")`` for the first bad one, ``<what>`` being the field's ``description`` (or, for a
    field's own validator, its message)."""
    try:
        return model.model_validate(values)
    except ValidationError as exc:
        first = exc.errors(include_url=False)[0]
        key = str(first["loc"][0]) if first["loc"] else ""
        field = model.model_fields.get(key)
        if first["type"] == "value_error" or field is None or not field.description:
            expected = _expected(first)
        else:
            expected = field.description
        raise ValueError(f"{key}={values.get(key)!r:.80}: expected {expected}") from None


E = TypeVar("E", bound=Exception)


def field_path(loc: tuple[int | str, ...]) -> str:
    """``("episodes", 3, "seed")`` -> ``episodes[3].seed``."""
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def _expected(error: Any) -> str:
    """What the field should be, in words, for one pydantic error."""
    kind, ctx, msg = error["type"], error.get("ctx") or {}, error["msg"]
    words = {
        "int_type": "an integer", "int_from_float": "an integer", "int_parsing": "an integer",
        "float_type": "a number", "finite_number": "a finite number", "string_type": "a string",
        "bool_type": "true or false", "list_type": "a list", "dict_type": "an object", "model_type": "an object",
        "model_attributes_type": "an object", "missing": "a value (the field is missing)",
        "none_required": "null", "string_unicode": "valid Unicode text (a lone surrogate is not)",
    }
    if kind in words:
        return words[kind]
    bounds = {"greater_than_equal": (">=", "ge"), "greater_than": (">", "gt"), "less_than_equal": ("<=", "le"),
              "less_than": ("<", "lt")}
    if kind in bounds:
        sign, key = bounds[kind]
        return f"a value {sign} {ctx.get(key)}"
    if kind == "too_short":
        return "a non-empty list" if ctx.get("min_length") == 1 else f"at least {ctx.get('min_length')} entries"
    if kind == "too_long":
        return f"at most {ctx.get('max_length'):,} entries"
    if kind == "string_too_short":
        return "a non-empty string" if ctx.get("min_length") == 1 else f"at least {ctx.get('min_length')} characters"
    if kind == "string_too_long":
        return f"at most {ctx.get('max_length'):,} characters"
    if kind == "value_error":
        return msg.removeprefix("Value error, ")
    return msg.removeprefix("Input should be ")


def describe(exc: ValidationError, what: str = "an object") -> str:
    """The first error of ``exc`` as ``field '<path>' is <value>; expected <what>`` (and how many
    more); ``what`` names the whole document, for a document that is not a JSON object."""
    errors = exc.errors(include_url=False)
    first = errors[0]
    where = field_path(tuple(first["loc"]))
    if first["type"] == "missing":
        text = f"field {where!r} is missing" if where else "a field is missing"
    elif first["type"] == "value_error":
        value, shown = first.get("input"), ""
        if not isinstance(value, (dict, list)) or (isinstance(value, list) and len(repr(value)) <= 60):
            shown = f" is {_as_json(value)}"
        text = (f"field {where!r}{shown}: " if where else "") + _expected(first)
    else:
        value = first.get("input")
        shown = f"a list of {len(value)}" if isinstance(value, list) else "an object" if isinstance(value, dict) \
            else _as_json(value)
        text = f"field {where!r} is {shown}; expected {_expected(first)}" if where else \
            f"holds a JSON {json_type(value)}, not {what}"
    if len(errors) > 1:
        text += f" ({len(errors) - 1} more error{'s' if len(errors) > 2 else ''})"
    return text


def _as_json(value: Any) -> str:
    """A value as the file spells it (``null``, ``true``), else its repr, cut at 60 characters."""
    if value is None or isinstance(value, bool):
        return json.dumps(value)
    return f"{value!r:.60}"


def json_type(value: Any) -> str:
    return {dict: "object", list: "array", str: "string", bool: "boolean", type(None): "null"}.get(
        type(value), "number")


def validate(model: type[M], doc: Any, where: str, error: type[E], fix: str = "", what: str = "an object") -> M:
    """``doc`` checked against ``model``; raises ``error("<where>: field '<path>' is <value>;
    expected <what><fix>")`` with the first problem found (``what`` names the document)."""
    try:
        return model.model_validate(doc)
    except ValidationError as exc:
        raise error(f"{where}: {describe(exc, what)}{fix}") from None
    except RecursionError:
        raise error(f"{where}: nested too deeply (more than {MAX_DEPTH} levels){fix}") from None


def parse_json(text: str | bytes, where: str, error: type[E], fix: str = "") -> Any:
    """JSON text parsed, with its errors (syntax, deep nesting, bad UTF-8, lone surrogates in
    ``\\u`` escapes) raised as ``error`` naming ``where``; the document may be nested at most
    :data:`MAX_DEPTH` levels."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise error(f"{where}: not valid JSON ({exc}){fix}") from None
    except UnicodeDecodeError as exc:
        raise error(f"{where}: not UTF-8 text ({exc}){fix}") from None
    except RecursionError:
        raise error(f"{where}: JSON nested too deeply (more than {MAX_DEPTH} levels){fix}") from None
    if _depth_over(doc, MAX_DEPTH):
        raise error(f"{where}: JSON nested too deeply (more than {MAX_DEPTH} levels){fix}")
    return doc


def _depth_over(doc: Any, limit: int) -> bool:
    """Whether ``doc`` nests lists and objects more than ``limit`` levels deep."""
    level = [doc]
    for _ in range(limit + 1):
        level = [v for x in level if isinstance(x, (dict, list)) for v in (x.values() if isinstance(x, dict) else x)
                 if isinstance(v, (dict, list))]
        if not level:
            return False
    return True


def load_weights(path: Any, error: type[E], fix: str = "", where: str | None = None) -> Any:
    """A torch file read with ``torch.load(weights_only=True)`` (tensors and plain values only:
    nothing in the file can run code); a truncated, random or pickle-payload file is ``error``
    naming ``where`` (default: ``path``) and the first line of torch's reason, whatever torch
    raised."""
    import torch

    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises UnpicklingError, RuntimeError, EOFError, IndexError, ...
        import pickle

        if isinstance(exc, pickle.UnpicklingError):
            reason = "not a torch file, or it holds Python objects, which a weights-only load refuses; nothing ran"
        else:
            reason = (str(exc).strip().splitlines() or [""])[0].split(". ")[0][:160]
        what = f"{where or path}: cannot be read as a weights-only torch file"
        raise error(f"{what} ({type(exc).__name__}: {reason}){fix}") from None
