"""Depth-image inputs from other tools: autolab_core ``.intr`` intrinsics (gqcnn's calib files)."""

import json

import pytest

from benchbin.errors import DepthImageError
from benchbin.vision.depth import load_intrinsics


def test_autolab_intr_file_reads_like_plain_json(tmp_path):
    autolab = {
        "_cy": 191.75,
        "_cx": 255.5,
        "_fy": 552.5,
        "_height": 386,
        "_fx": 552.0,
        "_width": 516,
        "_skew": 0.0,
        "_K": 0,
        "_frame": "phoxi",
    }
    (tmp_path / "phoxi.intr").write_text(json.dumps(autolab))
    (tmp_path / "plain.json").write_text(
        json.dumps({"fx": 552.0, "fy": 552.5, "cx": 255.5, "cy": 191.75, "width": 516, "height": 386})
    )
    a, b = load_intrinsics(tmp_path / "phoxi.intr"), load_intrinsics(tmp_path / "plain.json")
    assert a == b
    assert (a.fx, a.fy, a.cx, a.cy, a.width, a.height) == (552.0, 552.5, 255.5, 191.75, 516, 386)


def test_autolab_intr_missing_key_is_named(tmp_path):
    (tmp_path / "bad.intr").write_text(json.dumps({"_fx": 500.0, "_fy": 500.0, "_cx": 1.0, "_width": 4, "_height": 4}))
    with pytest.raises(DepthImageError, match=r"bad\.intr: missing cy"):
        load_intrinsics(tmp_path / "bad.intr")
