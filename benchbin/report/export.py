"""``benchbin report --csv DIR`` / ``--parquet DIR``: the per-attempt and per-trial tables of the
report's runs (``attempts.csv``, ``trials.csv`` or ``.parquet``), one ``run`` column telling the
runs apart. Nested values (``info``, a trial's ``objects``) are written as JSON text."""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import InputError


def _flat(df):
    out = df.copy()
    for col in ("info", "objects"):
        if col in out:
            out[col] = [json.dumps(v, sort_keys=True, default=float) for v in out[col]]
    return out


def export_tables(runs, names: list[str], out_dir: Path, fmt: str) -> list[Path]:
    import pandas as pd

    if fmt not in ("csv", "parquet"):
        raise ValueError(f"format must be csv or parquet (got {fmt!r})")
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{out_dir}: cannot write the tables there ({exc.strerror})") from None
    written = []
    for kind in ("attempts", "trials"):
        df = pd.concat([_flat(getattr(r, kind)).assign(run=n) for r, n in zip(runs, names)], ignore_index=True)
        df = df[["run", *[c for c in df.columns if c != "run"]]]
        path = out_dir / f"{kind}.{fmt}"
        if fmt == "csv":
            df.to_csv(path, index=False)
        else:
            df.to_parquet(path, index=False)
        written.append(path)
    return written
