"""The GQ-CNN models benchbin ships, by policy name: where their cards live and what builds them.

    dexnet-2.0             -> models/dexnet-2.0.json           protocols/train-dexnet20.yaml
    dexnet-2.1, eps = E    -> models/dexnet-2.1-epsE.json      protocols/train-dexnet21-epsE.yaml
                              (E in 0.1, 0.5, 0.9: the paper's noise levels; it fine-tunes the 2.0 model)
    svm, rf                -> models/svm.json, models/rf.json  protocols/train-svm.yaml, train-rf.yaml
                              (baseline cards + skops parameters, on the 2.0 model's fc4 features)

The cards are the package data of ``benchbin_models`` (``benchbin/shipped.py``): the checkout's
``models/`` folder in an editable install, site-packages in a wheel's, where the weights come from
companion wheels.
A card that is not there is a ``ModelError`` naming the card's path, the protocol that builds it
and, for 2.1, the shipped eps values.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from benchbin.errors import ModelError
from benchbin.shipped import models_dir, weights_file

MODELS_DIR = models_dir()  # the checkout's models/ (editable install), or the wheel's benchbin_models
DEXNET20_PROTOCOL = "protocols/train-dexnet20.yaml"
DEXNET21_PROTOCOL = "protocols/train-dexnet21-eps{eps}.yaml"  # one protocol per noise level
DEXNET21_EPS = (0.1, 0.5, 0.9)


def eps_text(eps: float) -> str:
    """0.9 -> '0.9' (the spelling in file names and messages)."""
    return f"{eps:g}"


def shipped_eps_text() -> str:
    return ", ".join(eps_text(e) for e in DEXNET21_EPS)


def check_eps(eps: float) -> float:
    """``eps`` when it is a shipped 2.1 noise level, else ValueError listing the shipped values."""
    for e in DEXNET21_EPS:
        if abs(eps - e) < 1e-9:
            return e
    raise ValueError(f"no shipped dexnet-2.1 model for eps={eps!r}; shipped eps values: {shipped_eps_text()}")


@dataclass(frozen=True)
class ShippedModel:
    policy: str  # the policy name
    file_stem: str  # the card is <models>/<file_stem>.json
    build: str  # the command that builds it
    detail: str = ""  # e.g. " (eps=0.9; shipped eps values: 0.1, 0.5, 0.9)"
    needs: str = ""  # what the build starts from

    def card_path(self) -> Path:
        return MODELS_DIR / f"{self.file_stem}.json"

    def resolve(self) -> Path:
        """The card's path, or ModelError when it is missing."""
        card = self.card_path()
        if not card.is_file():
            raise ModelError(
                f"{card}: shipped model card of policy {self.policy!r}{self.detail} not found; "
                f"build it with `benchbin run {self.build}`{self.needs}"
            )
        return card


def dexnet20() -> ShippedModel:
    return ShippedModel("dexnet-2.0", "dexnet-2.0", DEXNET20_PROTOCOL)


def dexnet21(eps: float) -> ShippedModel:
    e = check_eps(eps)
    return ShippedModel(
        "dexnet-2.1",
        f"dexnet-2.1-eps{eps_text(e)}",
        DEXNET21_PROTOCOL.format(eps=eps_text(e)),
        f" (eps={eps_text(e)}; shipped eps values: {shipped_eps_text()})",
        f" (it fine-tunes {MODELS_DIR / 'dexnet-2.0.json'}, built by {DEXNET20_PROTOCOL})",
    )


def check_card(card_path: Path) -> Path:
    """``card_path`` when it is a readable benchbin model card whose weights file is found;
    ModelError naming the file otherwise. The weights are read (and their checksum and shapes
    checked) only when the model is loaded."""
    from benchbin.learn.card import read_card

    card = read_card(card_path)
    return _beside(card_path, card.weights.file, "weights", card.training.protocol, "rebuild it with the training")


def _beside(card_path: Path, name: str, what: str, protocol: str | None, verb: str) -> Path:
    """``card_path`` when the card's ``what`` file ``name`` is next to it or comes from a companion
    wheel (``benchbin.shipped.weights_file``); ModelError naming the protocol that makes it otherwise."""
    path = weights_file(card_path, name)
    if not path.is_file():
        hint = f"; {verb} protocol {protocol!r}" if protocol else ""
        raise ModelError(
            f"{card_path}: {what} file {path} not found (next to the card, or from an installed "
            f"companion wheel of benchbin's weights){hint}"
        )
    return card_path


BASELINE_PROTOCOL = "protocols/train-{kind}.yaml"  # one per kind: svm, rf


def baseline(kind: str) -> ShippedModel:
    """The shipped SVM or RF baseline (``models/<kind>.json`` + ``.skops``), fitted on the fc4
    features of the shipped Dex-Net 2.0 model."""
    return ShippedModel(
        kind,
        kind,
        BASELINE_PROTOCOL.format(kind=kind),
        "",
        f" (it is fitted on the features of {MODELS_DIR / 'dexnet-2.0.json'}, built by {DEXNET20_PROTOCOL})",
    )


def check_baseline_card(card_path: Path, kind: str):
    """The card at ``card_path`` (a BaselineCard) when it is a readable baseline card of ``kind``
    whose parameter file is next to it; ModelError naming the file otherwise (the parameters and the
    feature model are checked when the baseline is loaded)."""
    from benchbin.learn.baseline_card import read_baseline_card

    card = read_baseline_card(card_path)
    if card.kind != kind:
        raise ModelError(f"{card_path}: a {card.kind} baseline card; the {kind} policy needs a {kind} one")
    _beside(card_path, card.parameters.file, "parameter", card.training.protocol, "refit it with the")
    return card
