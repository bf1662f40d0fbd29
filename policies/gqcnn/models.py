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
and, for 2.1, the shipped eps values. A card that is there is read by benchbin's one card reader
(``benchbin.learn.card_file``, through ``read_card`` and ``read_baseline_card``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from benchbin.errors import ModelError
from benchbin.shipped import models_dir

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
