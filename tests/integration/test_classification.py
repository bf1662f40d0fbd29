"""Classification protocols (the paper's Table 1) on a tiny dataset and a GQ-CNN card."""

import json

import pytest
import torch
import yaml

from benchbin.learn.card import save_model
from benchbin.learn.gqcnn import GQCNN


@pytest.mark.train
def test_classification_protocol_scores_every_classifier(cli, tmp_path):
    (tmp_path / "data.yaml").write_text(
        yaml.safe_dump(
            {
                "benchbin": 2,
                "name": "d20",
                "seed": 4,
                "objects": {"set": "primitives", "names": ["box_30x40x60", "cylinder_r20_h40", "box_40x40x40"]},
                "dataset": {"kind": "dexnet-2.0", "max_poses": 2, "cameras_per_pose": 3, "pose_grasps": 20},
            }
        )
    )
    save_model(GQCNN(torch.Generator().manual_seed(1)), tmp_path / "models", "net")
    path = tmp_path / "cls.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "benchbin": 2,
                "name": "cls",
                "seed": 2,
                "classification": {
                    "dataset": {"path": "data/d20", "protocol": "data.yaml", "set": ["dataset.max_datapoints=300"]},
                    "paper": "table1",
                    "baseline": {"n_estimators": 3, "max_samples": 100},
                    "classifiers": [
                        {"label": "SVM", "kind": "svm", "model": "models/net.json"},
                        {"label": "RF", "kind": "rf", "model": "models/net.json"},
                        {"label": "GQ-CNN transfer", "kind": "gqcnn", "model": "models/net.json"},
                    ],
                },
            }
        )
    )
    code, out, err = cli("run", path, "--out", tmp_path / "run", "--workers", 1, "--no-progress")
    assert code == 0, err
    code, out, err = cli("report", tmp_path / "run", "--json")
    assert code == 0, err
    rows = json.loads(out)
    assert [r["label"] for r in rows] == ["SVM", "RF", "GQ-CNN transfer"]
    for r in rows:
        assert 0 <= r["accuracy"] <= 1 and (r["ap"] is None or 0 <= r["ap"] <= 1)
    assert rows[0]["paper_accuracy"] == pytest.approx(0.916) and rows[2]["paper_ap"] == 0.64
    assert [r["tuning"] for r in rows] == [None, None, None]  # a version-2 protocol fits its baselines untuned
    meta = json.loads((tmp_path / "run" / "run.json").read_text())
    assert meta["train_datapoints"] + meta["val_datapoints"] == 300
    # every classifier's q per validation row, whose scores are the rows' (what the claims bootstrap)
    import numpy as np
    from sklearn.metrics import average_precision_score

    with np.load(tmp_path / "run" / "predictions.npz") as z:
        assert json.loads(str(z["classifiers"])) == ["SVM", "RF", "GQ-CNN transfer"]
        assert len(z["label"]) == len(z["group"]) == len(z["q0"]) == meta["val_datapoints"]
        for i, r in enumerate(rows):
            if r["ap"] is not None:
                assert average_precision_score(z["label"], z[f"q{i}"]) == pytest.approx(r["ap"])


def test_classification_protocol_needs_its_models(cli, tmp_path):
    path = tmp_path / "cls.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "benchbin": 2,
                "name": "cls",
                "classification": {
                    "dataset": {"path": "nowhere", "protocol": "data.yaml"},
                    "classifiers": [{"label": "SVM", "kind": "svm", "model": "models/net.json"}],
                },
            }
        )
    )
    (tmp_path / "data.yaml").write_text("benchbin: 2\n")
    code, _, err = cli("validate", path)
    assert code == 2 and "classification.classifiers.0.model" in err
