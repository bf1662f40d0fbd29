"""A shard's ``index.parquet``: one row per datapoint of the buffered jobs, the format's columns
(object, image_id, job, label, robust_epsilon) first, then the generator's own in name order."""

from __future__ import annotations

import numpy as np

from .job_check import PendingJob
from .layout import REQUIRED_COLUMNS


def index_bytes(pending: list[PendingJob], column_names: set[str] | None, columns: dict[str, str] | None) -> bytes:
    """The parquet file of ``pending``'s datapoints; ``column_names`` are the jobs' columns and
    ``columns`` their stored types (None until a job with datapoints fixed them)."""
    # imported here: pandas + pyarrow take ~0.6 s to import (measured), and only a shard commit needs them
    import pandas as pd
    import pyarrow as pa
    import pyarrow.parquet as pq

    names = sorted(column_names or ())
    data: dict[str, np.ndarray] = {}
    for name in names:
        parts = [p.columns[name] for p in pending if p.n]
        typ = (columns or {}).get(name)
        if parts:
            data[name] = np.concatenate(parts)
        else:
            data[name] = np.empty(0, dtype=object if typ in (None, "str") else typ)
    jobs = (
        np.concatenate([np.full(p.n, p.key, dtype=object) for p in pending]) if pending else np.empty(0, dtype=object)
    )
    label = np.concatenate([p.arrays["label"] for p in pending])
    eps = np.concatenate([p.arrays["robust_epsilon"] for p in pending])
    ordered = {
        "object": data.pop("object"),
        "image_id": data.pop("image_id"),
        "job": jobs,
        "label": label,
        "robust_epsilon": eps,
        **data,
    }
    schema_types = {"str": pa.string(), "int64": pa.int64(), "float64": pa.float64(), "bool": pa.bool_()}
    fields = []
    for name, values in ordered.items():
        if name == "job":
            typ = pa.string()
        elif name == "label":
            typ = pa.uint8()
        elif name == "robust_epsilon":
            typ = pa.float32()
        else:
            typ = schema_types.get((columns or {}).get(name) or REQUIRED_COLUMNS.get(name, "str"))
        fields.append(pa.field(name, typ))
    table = pa.Table.from_pandas(pd.DataFrame(ordered), schema=pa.schema(fields), preserve_index=False)
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    return sink.getvalue().to_pybytes()
