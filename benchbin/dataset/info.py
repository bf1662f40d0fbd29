"""What a training dataset holds, in one summary (``benchbin dataset info`` prints it; the keys are
pinned for scripts)."""

from __future__ import annotations


def dataset_info(ds) -> dict:
    """The summary ``dataset info`` prints; the keys are pinned for scripts."""
    splits = {}
    for by in ("image", "object"):
        train, val = ds.split(by, 0.2, 0)
        splits[by] = {"train": int(len(train)), "val": int(len(val))}
    meta = ds.manifest["meta"]
    c = ds.counts
    return {
        "path": str(ds.path),
        "kind": ds.kind,
        "format": ds.manifest["format"],
        "complete": ds.complete,
        "datapoints": c["datapoints"],
        "positives": c["positives"],
        "positive_rate": c["positive_rate"],
        "shards": c["shards"],
        "jobs": c["jobs"],
        "objects": int(ds.index["object"].nunique()),
        "images": int(ds.index["image_id"].nunique()),
        "columns": [col for col in ds.index.columns if col not in ("row", "shard")],
        "protocol_hash": meta.get("protocol_hash"),
        "seed": meta.get("seed"),
        "splits": splits,
    }
