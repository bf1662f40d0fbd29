"""The one reader of benchbin's card files: a model card (``card.py``) or a baseline card
(``baseline_card.py``), each a JSON object next to the file it describes.

``read_card_file(path, fmt)`` checks, in this order, and raises ``ModelError`` naming the card file
and the field at the first problem: the file exists and holds a JSON object; its ``format`` is the
kind of card asked for (``fmt.format``: a model card is not a baseline card); its
``format_version`` is the one this benchbin reads; the object validates against the card's pydantic
schema (the first problem, with its field's path). With ``companion=True`` it also checks the file
the card describes (``weights.file`` of a model card, ``parameters.file`` of a baseline card): a
bare file name, found next to the card or in an installed companion wheel of benchbin's weights
(``benchbin.shipped.weights_file``). Its contents (sha256, tensors, fitted objects) are checked by
the loaders, which read it. Every message ends with the card's rebuild hint when its
``training.protocol`` names the protocol that builds it. Nothing here imports torch or
scikit-learn.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from pydantic import BaseModel, ValidationError

from benchbin.errors import ModelError, first_validation_problem
from benchbin.shipped import weights_file


@dataclass(frozen=True)
class CardFormat:
    """A kind of card file and how to read it."""

    format: str  # the card's "format" value, e.g. "benchbin-model-card"
    version: int  # the format_version this benchbin reads
    schema: type[BaseModel]  # validates the whole JSON object
    what: str  # the kind of card in messages: "model card"
    companion_field: str  # the field whose ``file`` names the file the card describes: "weights"
    companion_what: str  # that file in messages: "weights"
    hint: Callable[[str | None], str]  # the rebuild hint from the card's training.protocol (None: none)


@dataclass(frozen=True)
class CardFile:
    path: Path  # the card file
    card: BaseModel  # the validated card (an instance of the format's schema)
    hint: str  # its rebuild hint, for the loaders' own messages
    companion: Path | None  # the file the card describes; None unless asked for


def read_card_file(card_path: str | Path, fmt: CardFormat, *, companion: bool = False) -> CardFile:
    """The card at ``card_path`` after the checks of the module docstring; ModelError otherwise."""
    card_path = Path(card_path)
    if not card_path.is_file():
        raise ModelError(f"{card_path}: {fmt.what} not found")
    try:
        raw = json.loads(card_path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ModelError(f"{card_path}: not a readable JSON {fmt.what} ({e})") from None
    if not isinstance(raw, dict):
        raise ModelError(f"{card_path}: a {fmt.what} must be a JSON object (got {type(raw).__name__})")
    hint = fmt.hint(_protocol(raw))
    if raw.get("format") != fmt.format:
        raise ModelError(f"{card_path}: format: not a benchbin {fmt.what} (got {raw.get('format')!r}){hint}")
    if raw.get("format_version") != fmt.version:
        raise ModelError(
            f"{card_path}: format_version: this benchbin reads version {fmt.version} "
            f"(got {raw.get('format_version')!r}){hint}"
        )
    try:
        card = fmt.schema.model_validate(raw)
    except ValidationError as e:
        raise ModelError(f"{card_path}: {first_validation_problem(e)}{hint}") from None
    found = _companion(card_path, card, fmt, hint) if companion else None
    return CardFile(card_path, card, hint, found)


def _protocol(raw: dict) -> str | None:
    training = raw.get("training")
    protocol = training.get("protocol") if isinstance(training, dict) else None
    return protocol if isinstance(protocol, str) else None


def _companion(card_path: Path, card: BaseModel, fmt: CardFormat, hint: str) -> Path:
    name = getattr(card, fmt.companion_field).file
    if Path(name).name != name:
        raise ModelError(
            f"{card_path}: {fmt.companion_field}.file must be a file name next to the card (got {name!r}){hint}"
        )
    path = weights_file(card_path, name)
    if not path.is_file():
        raise ModelError(
            f"{card_path}: {fmt.companion_what} file {path} not found (next to the card, or from an installed "
            f"companion wheel of benchbin's weights){hint}"
        )
    return path
