"""What the baseline tests share: separable depth crops, a GQ-CNN card with its features
(``make_store``) and the SVM / random-forest baselines fitted on them with fixed settings
(``fit_all``, ``tune`` off; the sweep: test_baseline_tuning.py); each test module wraps them in its
own module fixtures ``store`` and ``fitted``."""

import numpy as np
import torch

from benchbin.learn.baseline_fit import fit_baseline_on_features
from benchbin.learn.baseline_predict import baseline_config
from benchbin.learn.card import load_model, save_model
from benchbin.learn.data import ArrayData
from benchbin.learn.features import FeatureExtractor
from benchbin.learn.gqcnn import GQCNN

NORM = (0.69, 0.012, 0.68, 0.011)
UNTUNED = dict(tune=False)  # the configured values as they are, no sweep
FAST_SVM = dict(n_estimators=10, max_samples=100, **UNTUNED)  # the shape of the real thing, sized for a test


def separable(n: int, seed: int, name: str) -> ArrayData:
    """Depth crops of a table at ~0.7 m with one bump: tall (3-5 cm, label 1) or low (0-1.2 cm, label 0)."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[:32, :32]
    label = (np.arange(n) % 2).astype(np.uint8)
    rng.shuffle(label)
    h = np.where(label == 1, rng.uniform(0.03, 0.05, n), rng.uniform(0.0, 0.012, n))
    table = 0.7 + rng.normal(0, 0.005, n)
    cy, cx = rng.uniform(10, 22, (2, n))
    r = rng.uniform(3, 7, n)
    blob = np.exp(-((yy - cy[:, None, None]) ** 2 + (xx - cx[:, None, None]) ** 2) / (2 * r[:, None, None] ** 2))
    crops = (table[:, None, None] - h[:, None, None] * blob + rng.normal(0, 0.0005, (n, 32, 32))).astype(np.float32)
    depth = (table - h - rng.uniform(0.005, 0.02, n)).astype(np.float32)
    return ArrayData(crops, depth, label, name=name)


def make_store(folder):
    """A model card of GQCNN(seed 0) in ``folder``, the loaded model, its features for train / test."""
    model = GQCNN(torch.Generator().manual_seed(0))
    model.set_normalization(*NORM)
    card = save_model(model, folder, "gq-random")
    loaded = load_model(card)  # what every baseline here uses: the card's (bf16-rounded) weights
    extractor = FeatureExtractor.from_card(card)
    train, test = separable(160, 1, "train"), separable(80, 2, "test")
    return dict(
        folder=folder,
        card=card,
        model=loaded,
        extractor=extractor,
        train=train,
        test=test,
        f_train=extractor.of(train),
        f_test=extractor.of(test),
    )


def fit_all(store):
    """The baselines "svm", "rf" and "svm-linear" fitted untuned on ``store``'s training features."""
    cfg = {
        "svm": baseline_config(kind="svm", **FAST_SVM),
        "rf": baseline_config(kind="rf", **UNTUNED),
        "svm-linear": baseline_config(kind="svm", svm_kernel="linear", **FAST_SVM),
    }
    return {
        k: fit_baseline_on_features(c, store["f_train"], store["train"].label, store["extractor"])
        for k, c in cfg.items()
    }
