"""What tests build from: the repository's folders and a protocol from a minimal valid base.

``make_protocol(**sections)`` is a validated ``Protocol``: the base (``benchbin: 2``, name ``t``, the
primitives, one condition ``c`` of one trial, ``policies: [random]``) deep-merged with the layers and
sections given (mappings merge key by key, anything else, lists included, replaces; ``objects`` is
replaced whole: a set and a folder exclude each other); ``count`` sets the heap size of the one
condition. ``protocol_file(path, **sections)`` writes the same protocol as YAML (for CLI tests;
``check=False`` writes one the schema refuses, for tests of that error) and ``protocol_text(**sections)``
gives its YAML text. A protocol that runs no trials lays ``NO_TRIALS`` over the base (no conditions, no
policies: a dataset), and ``objects=None`` too where it opens no objects (training, classification).
Tests import these names as they import ``rig_fakes`` (``tests/`` is on ``sys.path`` through
``tests/conftest.py``); the ``make_protocol`` and ``protocol_file`` fixtures of conftest.py give the
same builders.
"""

from __future__ import annotations

import copy
from pathlib import Path

import yaml

from benchbin.protocol.schema import Protocol

TESTS = Path(__file__).resolve().parent
REPO_ROOT = TESTS.parent
DATA = TESTS / "data"

BASE = {
    "benchbin": 5,
    "name": "t",
    "objects": {"set": "primitives"},
    "conditions": [{"name": "c", "heap": {"count": 3}, "trials": 1}],
    "policies": ["random"],
}


# top-level sections a layer replaces whole instead of merging into
REPLACED = {"objects"}

# the layer of a protocol that runs no trials (a dataset; with objects=None, training or classification)
NO_TRIALS = {"conditions": [], "policies": []}

# a Dex-Net 2.0 dataset of three primitives (2 poses x 3 cameras, 30 grasps a pose): built in seconds,
# the data the training and baseline-fitting tests train on (lay it over NO_TRIALS)
TINY_DEXNET20_DATASET = {
    "name": "d20",
    "seed": 4,
    "objects": {"set": "primitives", "names": ["box_30x40x60", "cylinder_r20_h40", "box_40x40x40"]},
    "dataset": {"kind": "dexnet-2.0", "max_poses": 2, "cameras_per_pose": 3, "pose_grasps": 30},
}


def merged(base: dict, top: dict, replaced: frozenset | set = frozenset()) -> dict:
    """``base`` with ``top`` laid over it: mappings merge key by key (those named in ``replaced``
    are replaced), any other value replaces."""
    out = copy.deepcopy(base)
    for key, value in top.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict) and key not in replaced:
            out[key] = merged(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def protocol_dict(*layers: dict, count: int | None = None, **sections) -> dict:
    """The raw protocol: ``BASE``, then each of ``layers``, then ``sections``, merged in that order;
    ``count`` (when given) is the heap size of the single condition."""
    data = copy.deepcopy(BASE)
    for layer in (*layers, sections):
        data = merged(data, layer, REPLACED)
    if count is not None:
        if len(data["conditions"]) != 1:
            raise ValueError(f"count={count} needs exactly one condition, the protocol has {len(data['conditions'])}")
        data["conditions"][0]["heap"]["count"] = count
    return data


def make_protocol(*layers: dict, count: int | None = None, **sections) -> Protocol:
    """``protocol_dict(...)`` validated as a ``Protocol`` (no version defaults: the schema's own)."""
    return Protocol.model_validate(protocol_dict(*layers, count=count, **sections))


def protocol_text(*layers: dict, count: int | None = None, check: bool = True, **sections) -> str:
    """``protocol_dict(...)`` as YAML text; checked against the schema first unless ``check`` is False
    (a test of the error an invalid protocol gets)."""
    data = protocol_dict(*layers, count=count, **sections)
    if check:
        Protocol.model_validate(data)
    return yaml.safe_dump(data, sort_keys=False)


def protocol_file(path: str | Path, *layers: dict, count: int | None = None, check: bool = True, **sections) -> Path:
    """``protocol_text(...)`` written to ``path`` (a ``.yaml`` file, or a folder to hold ``protocol.yaml``);
    checked against the schema first unless ``check`` is False, so a test never runs an invalid file by mistake."""
    text = protocol_text(*layers, count=count, check=check, **sections)
    path = Path(path)
    if path.suffix not in (".yaml", ".yml"):
        path = path / "protocol.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path
