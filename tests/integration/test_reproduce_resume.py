"""benchbin reproduce with a real stage: the Dex-Net 2.0 dataset stage, killed after its first shard,
resumes under the same key to the dataset an uninterrupted run makes; a changed scale override
makes it again from an empty folder."""

from __future__ import annotations

import json
import shutil

import numpy as np

from benchbin.dataset.reader import Dataset
from benchbin.reproduce import Chain, Scale, reproduce, shipped_stages
from benchbin.reproduce.cache import read_state, state_path
from benchbin.reproduce.scales import SMOKE

SMALL = (
    'objects.names=["001", "002", "003", "004", "005", "006"]',
    "dataset.max_poses=2",
    "dataset.cameras_per_pose=3",
    "dataset.pose_grasps=50",
    "dataset.shard_size=10",
    "dataset.max_datapoints=60",
)


def _chain(out, extra=()):
    stage = next(s for s in shipped_stages() if s.name == "dataset-dexnet20")
    scale = Scale("small", "", {"dataset-dexnet20": SMALL + tuple(extra)})
    return Chain(out=out, scale=scale, stages=[stage], workers=1, progress=False)


def _rows(path):
    ds = Dataset.open(path)
    rows = np.arange(len(ds.index))
    return ds.arrays(rows)["crops"], ds.index.reset_index(drop=True)


def test_a_killed_dataset_stage_resumes_to_the_uninterrupted_dataset(tmp_path):
    assert SMOKE.for_stage("dataset-dexnet20")  # the stage the smoke chain narrows too
    chain = _chain(tmp_path / "c")
    assert [o.status for o in reproduce(chain)] == ["ran"]
    data = chain.out / "dataset-dexnet20"
    crops, index = _rows(data)
    assert len(index) == 60
    # a kill after the first shard: later shards gone, the manifest incomplete, the state 'running'
    shards = sorted((data / "shards").iterdir())
    assert len(shards) >= 2
    for s in shards[1:]:
        shutil.rmtree(s)
    manifest = json.loads((data / "manifest.json").read_text())
    manifest["complete"] = False
    (data / "manifest.json").write_text(json.dumps(manifest))
    state = read_state(chain.out, "dataset-dexnet20")
    state.update(status="running", outputs={}, ended=None)
    state_path(chain.out, "dataset-dexnet20").write_text(json.dumps(state))

    lines: list[str] = []
    outcomes = reproduce(_chain(tmp_path / "c"), say=lines.append)
    assert [o.status for o in outcomes] == ["resumed"]
    assert any("resuming (its last run did not finish)" in line for line in lines)
    again, again_index = _rows(data)
    assert np.array_equal(again, crops) and again_index.equals(index)
    assert read_state(chain.out, "dataset-dexnet20")["status"] == "done"
    assert [o.status for o in reproduce(_chain(tmp_path / "c"))] == ["cached"]

    # another override: a new key, the folder made again from nothing
    outcomes = reproduce(_chain(tmp_path / "c", ["dataset.max_datapoints=40"]), say=lines.append)
    assert [o.status for o in outcomes] == ["ran"]
    assert len(Dataset.open(data).index) == 40
    assert any("its key changed at protocol_hash" in line for line in lines)
