"""``benchbin report`` on a classification run (``classification.json``): Table 1 of the grasp classifiers."""

import json


def test_classification_run_gives_table1(cli, tmp_path):
    d = tmp_path / "cls"
    d.mkdir()
    meta = {
        "name": "t1",
        "kind": "classification",
        "dataset": "data",
        "train_datapoints": 800,
        "val_datapoints": 200,
        "val_positive_rate": 0.2,
        "protocol": {},
    }
    rows = [
        {"label": "SVM", "kind": "svm", "accuracy": 0.9, "ap": 0.5, "paper_accuracy": 0.916, "paper_ap": 0.56},
        {
            "label": "GQ-CNN transfer",
            "kind": "gqcnn",
            "accuracy": 0.925,
            "ap": None,
            "paper_accuracy": 0.924,
            "paper_ap": 0.64,
        },
    ]
    (d / "run.json").write_text(json.dumps(meta))
    (d / "classification.json").write_text(json.dumps({"meta": meta, "rows": rows}))
    code, out, err = cli("report", d, "--json")
    assert code == 0 and [r["label"] for r in json.loads(out)] == ["SVM", "GQ-CNN transfer"]  # as before
    code, out, err = cli("report", d, "--out", tmp_path / "rep")
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "## Table 1: grasp classifiers" in md
    assert "| SVM | 90.0 [85.1, 93.4] | 0.50 | 91.6 | 0.56 |" in md  # Wilson over 200 datapoints
    assert "| GQ-CNN transfer | 92.5 [" in md and "| N/A | 92.4 | 0.64 |" in md
    assert (tmp_path / "rep" / "report.html").exists()
