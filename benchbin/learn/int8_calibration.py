"""A GQ-CNN's int8 calibration on disk, beside its model card, and what int8 costs in accuracy.

``<card stem>.int8.json`` (``models/dexnet-2.1-eps0.9.int8.json`` beside
``models/dexnet-2.1-eps0.9.json``) holds

    {"format": "benchbin-int8-calibration", "format_version": 1, "model": <card name>,
     "weights_sha256": <the card's weights.sha256>,
     "maxima": {"conv1_1": ..., ..., "fc3": ...},          # int8.POINTS, fp32 maxima
     "source": {"dataset", "dataset_manifest_sha256", "rows", "depth_noise", "seed"},
     "accuracy": {"rows", "ap_fp32", "ap_int8", "ap_delta", "max_abs_prob_delta",
                  "mean_abs_prob_delta", "cpu", "isa"},
     "ap_bound": 0.005, "meets_bounds": true, "created", "benchbin_version"}

``benchbin quantize CARD --dataset DIR`` writes it (``kinds/quantize.py`` picks the rows): the maxima
come from training rows of the dataset, the accuracy from its validation rows, fp32 against int8 on
the same crops, on the CPU that ran the command. ``meets_bounds``: int8's AP is within ``ap_bound``
of fp32's. A GQ-CNN policy's ``dtype: int8`` reads this file (the weights' sha256 must match the
card's: a retrained model needs a new calibration), and ``dtype: auto`` picks int8 only where it
exists and ``meets_bounds``.
"""

from __future__ import annotations

import json
from datetime import datetime, timezone
from pathlib import Path
from typing import Literal

import numpy as np
import torch
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ..versions import __version__
from benchbin.cache import atomic_write_bytes
from benchbin.errors import InputError, ModelError
from benchbin.learn.card import read_card
from benchbin.learn.gqcnn import GQCNN
from benchbin.learn.int8 import POINTS, activation_maxima

FORMAT = "benchbin-int8-calibration"
FORMAT_VERSION = 1
AP_BOUND = 0.005  # int8's AP within this of fp32's on the validation rows (the performance issue's bound)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class CalibrationSource(_Strict):
    dataset: str
    dataset_manifest_sha256: str
    rows: int = Field(gt=0)
    depth_noise: bool = Field(description="the training depth noise was added (the dataset was rendered without it)")
    seed: int


class Int8Accuracy(_Strict):
    rows: int = Field(gt=0)
    ap_fp32: float
    ap_int8: float
    ap_delta: float = Field(description="ap_int8 - ap_fp32")
    max_abs_prob_delta: float
    mean_abs_prob_delta: float
    cpu: str | None
    isa: list[str] | None


class Int8Calibration(_Strict):
    format: Literal["benchbin-int8-calibration"]
    format_version: Literal[1]
    model: str
    weights_sha256: str = Field(pattern=r"^[0-9a-f]{64}$")
    maxima: dict[str, float]
    source: CalibrationSource
    accuracy: Int8Accuracy
    ap_bound: float = Field(gt=0)
    meets_bounds: bool
    created: str
    benchbin_version: str


def calibration_path(card_path: str | Path) -> Path:
    card_path = Path(card_path)
    return card_path.with_name(card_path.stem + ".int8.json")


def read_calibration(card_path: str | Path) -> Int8Calibration:
    """The calibration beside ``card_path``; ModelError naming the file when it is missing,
    unreadable, or made for other weights."""
    card_path = Path(card_path)
    path = calibration_path(card_path)
    rebuild = f"make one with `benchbin quantize {card_path} --dataset DATASET_DIR`"
    if not path.is_file():
        raise ModelError(f"{path}: no int8 calibration for {card_path}; {rebuild}, or use dtype fp32")
    try:
        cal = Int8Calibration.model_validate(json.loads(path.read_text()))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ModelError(f"{path}: not a readable int8 calibration ({e}); {rebuild}") from None
    except ValidationError as e:
        err = e.errors()[0]
        field = ".".join(str(p) for p in err["loc"]) or "(top level)"
        raise ModelError(f"{path}: {field}: {err['msg']} (got {err.get('input')!r}); {rebuild}") from None
    missing = [p for p in POINTS if p not in cal.maxima]
    if missing:
        raise ModelError(f"{path}: maxima: no value for {missing}; {rebuild}")
    sha = read_card(card_path).weights.sha256
    if cal.weights_sha256 != sha:
        raise ModelError(
            f"{path}: weights_sha256 {cal.weights_sha256[:12]}... was calibrated for other weights than "
            f"{card_path}'s ({sha[:12]}...); {rebuild}"
        )
    return cal


def _probabilities(scorer, x: np.ndarray, z: np.ndarray) -> np.ndarray:
    return scorer.predict(x, z).astype(np.float64)


def calibrate(
    card_path: str | Path,
    model: GQCNN,
    calib: tuple[np.ndarray, np.ndarray],
    val: tuple[np.ndarray, np.ndarray, np.ndarray],
    source: dict,
) -> Int8Calibration:
    """The calibration of ``model`` (the card's) from the crops and depths ``calib``, and int8's
    accuracy against fp32 on ``val`` (crops, depths, labels). ``source``: ``CalibrationSource``'s
    fields."""
    from benchbin.learn.infer import Scorer
    from benchbin.report.average_precision import average_precision
    from benchbin.run.machine import machine_info

    cx, cz = calib
    vx, vz, vy = val
    if len(cx) == 0 or len(vx) == 0:
        raise InputError(f"int8 calibration needs calibration and validation rows (got {len(cx)} and {len(vx)})")
    maxima = activation_maxima(
        model,
        torch.from_numpy(np.ascontiguousarray(cx, np.float32)).unsqueeze(1),
        torch.from_numpy(np.ascontiguousarray(cz, np.float32)),
    )
    p32 = _probabilities(Scorer(model, dtype="fp32", channels_last=True, micro_batch=256), vx, vz)
    p8 = _probabilities(Scorer(model, dtype="int8", int8_maxima=maxima, micro_batch=256), vx, vz)
    ap32, ap8 = average_precision(p32, vy), average_precision(p8, vy)
    if ap32 is None or ap8 is None:
        raise InputError("int8 calibration: the validation rows hold no positive label, so AP is undefined")
    machine, card = machine_info(), read_card(card_path)
    delta = np.abs(p8 - p32)
    return Int8Calibration(
        format=FORMAT,
        format_version=FORMAT_VERSION,
        model=card.name,
        weights_sha256=card.weights.sha256,
        maxima=maxima,
        source=CalibrationSource(**source),
        accuracy=Int8Accuracy(
            rows=len(vx),
            ap_fp32=ap32,
            ap_int8=ap8,
            ap_delta=ap8 - ap32,
            max_abs_prob_delta=float(delta.max()),
            mean_abs_prob_delta=float(delta.mean()),
            cpu=machine["cpu"],
            isa=machine["isa"],
        ),
        ap_bound=AP_BOUND,
        meets_bounds=abs(ap8 - ap32) <= AP_BOUND,
        created=datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        benchbin_version=__version__,
    )


def write_calibration(card_path: str | Path, cal: Int8Calibration) -> Path:
    path = calibration_path(card_path)
    atomic_write_bytes(path, (json.dumps(cal.model_dump(), indent=2) + "\n").encode())
    return path
