"""The names and format number of a dataset folder's files (see ``store.py`` for the layout), and
reading its manifest."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import DatasetError

FORMAT = 1
MANIFEST = "manifest.json"
SHARDS = "shards"
MARKER = "commit.json"
INDEX = "index.parquet"

#: the per-datapoint arrays, their dtype and per-datapoint shape (``None``: the crop shape,
#: fixed by the first job with datapoints)
ARRAYS: dict[str, np.dtype] = {
    "crops": np.dtype(np.float32),
    "depth_m": np.dtype(np.float32),
    "robust_epsilon": np.dtype(np.float32),
    "label": np.dtype(np.uint8),
}
#: index columns every job must give (and their stored type)
REQUIRED_COLUMNS = {"object": "str", "image_id": "int64"}
#: index columns the writer fills itself: a generator may not pass these
RESERVED_COLUMNS = ("job", "label", "robust_epsilon", "row", "shard", "crops", "depth_m")


def read_manifest(path: Path) -> dict:
    """The manifest of dataset folder ``path``, its format checked."""
    path = Path(path)
    f = path / MANIFEST
    if not path.exists():
        raise DatasetError(f"{path}: dataset folder not found")
    if not path.is_dir():
        raise DatasetError(f"{path}: not a dataset folder (it is a file)")
    if not f.exists():
        raise DatasetError(f"{path}: not a dataset folder (no {MANIFEST})")
    try:
        manifest = json.loads(f.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DatasetError(f"{f}: corrupt ({exc})") from None
    if not isinstance(manifest, dict) or "format" not in manifest:
        raise DatasetError(f"{f}: not a dataset manifest (no 'format' field)")
    if manifest["format"] != FORMAT:
        raise DatasetError(
            f"{f}: format {manifest['format']!r}, but this benchbin reads format {FORMAT}; "
            f"regenerate the dataset with this version (or use the benchbin that wrote it)"
        )
    for key in ("kind", "meta", "counts"):
        if key not in manifest:
            raise DatasetError(f"{f}: field '{key}' missing")
    return manifest
