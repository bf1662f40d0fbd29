"""One camera-intrinsics type (benchbin.types.CameraIntrinsics) for observations, heap manifests and
the rig wire: its validation everywhere, and files written before it (a heap manifest, a rig server
journal, an observation's meta.json) still read the same."""

import json
import shutil

import numpy as np
import pytest
from pydantic import ValidationError

from benchbin.errors import HeapManifestError
from benchbin.heaps.manifest import manifest_json, read_manifest
from benchbin.cell.messages import ObservationMeta
from benchbin.types import CameraIntrinsics
from conftest import ROOT
from rig_fakes import FakeArm, request, serve

DATA = ROOT / "tests" / "data"
GOOD = {"fx": 525.0, "fy": 525.0, "cx": 319.5, "cy": 239.5, "width": 640, "height": 480}
# the meta.json of an observation served by a rig server before the one type (wire protocol 2)
META_BEFORE = {
    "trial_uid": "trial0001",
    "seq": 0,
    "intrinsics": dict(GOOD),
    "camera_pose": [[1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.7], [0.0, 0.0, 0.0, 1.0]],
    "n_objects": 3,
    "bin_box_px": None,
    "info": {},
}
BAD = [
    ({"fx": 0.0}, "focal lengths must be > 0"),
    ({"fy": -1.0}, "focal lengths must be > 0"),
    ({"cx": 700.0}, "principal point .* outside the 640x480 image"),
    ({"cy": -1.0}, "principal point .* outside the 640x480 image"),
    ({"width": 0}, "width must be a whole number of pixels > 0"),
    ({"height": 480.5}, "height must be a whole number"),
    ({"fx": float("nan")}, "fx must be a finite number"),
]


@pytest.mark.parametrize("change, why", BAD)
def test_made_in_python_bad_intrinsics_raise(change, why):
    with pytest.raises(ValueError, match=why):
        CameraIntrinsics(**{**GOOD, **change})


def test_values_are_kept_as_given():
    intr = CameraIntrinsics(np.float64(500.0), 500.0, 10, 20.5, np.int64(64), 48)
    assert type(intr.fx) is np.float64 and type(intr.cx) is int and type(intr.width) is np.int64
    assert intr.to_dict() == {"fx": 500.0, "fy": 500.0, "cx": 10, "cy": 20.5, "width": 64, "height": 48}


@pytest.mark.parametrize(
    "change, why",
    [
        *BAD[:5],
        ({"height": 480.5}, "intrinsics.height\n.*valid integer"),
        ({"fx": float("inf")}, "intrinsics.fx\n.*finite"),
        ({"k1": 0.1}, "intrinsics.k1\n.*Unexpected"),
    ],
)
def test_the_wire_refuses_bad_intrinsics(change, why):
    meta = {**META_BEFORE, "intrinsics": {**GOOD, **change}}
    with pytest.raises(ValidationError, match=why):
        ObservationMeta.model_validate(meta)


def test_an_observation_meta_from_before_reads_the_same():
    m = ObservationMeta.model_validate(json.loads(json.dumps(META_BEFORE)))
    assert m.intrinsics == CameraIntrinsics(**GOOD)
    assert m.model_dump() == META_BEFORE
    assert json.loads(m.model_dump_json()) == META_BEFORE


def test_a_heap_manifest_from_before_reads_and_writes_the_same():
    path = DATA / "heap-manifest-v1.json"  # written by benchbin before the one intrinsics type
    m = read_manifest(path)
    assert m.camera.intrinsics == CameraIntrinsics(132.2351972335638, 132.2351972335638, 79.5, 59.5, 160, 120)
    assert manifest_json(m) == path.read_text()


@pytest.mark.parametrize(
    "change, why",
    [
        ({"cx": 161.0}, r"camera.intrinsics: .*principal point \(161.0, 59.5\) is outside the 160x120 image"),
        ({"width": 160.5}, "camera.intrinsics.width"),
        ({"skew": 0.0}, "camera.intrinsics.skew"),
        ({"fy": 0.0}, "camera.intrinsics: .*focal lengths must be > 0"),
    ],
)
def test_a_manifest_with_bad_intrinsics_names_the_field(tmp_path, change, why):
    doc = json.loads((DATA / "heap-manifest-v1.json").read_text())
    doc["camera"]["intrinsics"].update(change)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(HeapManifestError, match=why):
        read_manifest(bad)


def test_a_rig_journal_from_before_restores_its_trial(tmp_path):
    state = tmp_path / "state"
    state.mkdir()
    shutil.copy(DATA / "rig-state-v2.jsonl", state / "state.jsonl")  # reset, observe, one execute
    lease = json.loads((state / "state.jsonl").read_text().splitlines()[1])["lease"]
    server = serve(FakeArm(), state)
    try:
        status, _, st = request(server, "GET", "/v2/status", lease=None)
        assert status == 200 and st["trial"]["uid"] == "trial0001" and st["trial"]["executed"] == ["x-1"]
        assert st["trial"]["last_seq"] == 0 and st["trial"]["n_objects"] == 2
        status, _, body = request(server, "GET", "/v2/observe?trial_uid=trial0001&seq=1", lease=lease)
        assert status == 200 and body[:2] == b"PK"
    finally:
        server.close()
