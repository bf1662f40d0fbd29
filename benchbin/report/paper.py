"""The paper's Tables 2 and 3 (Mahler & Goldberg 2017; shared/reference/PARAMETERS.md), and which
of a protocol's policies and conditions they describe.

Values per (row, heap size), as the paper prints them: one per metric of the registry that the paper
has (``Metric.in_paper``), in the registry's order: success %, AP % (None where the paper prints
N/A), % cleared, PPH.
Conditions match a paper column by their fixed heap count; a policy matches a row through
``report.paper_policies`` or its plugin name (``force-closure``, ``dexnet-2.0``, ``dexnet-2.1``
with its ``eps`` parameter, 0.9 by default).
"""

from __future__ import annotations

from .metric_registry import REGISTRY

PAPER_METRICS = tuple(m for m in REGISTRY if m.in_paper)  # the columns of the tables below

PAPER_TABLES = {
    "table2": {
        "Force Closure": {5: (54, None, 97, 271), 10: (55, None, 92, 276)},
        "Dex-Net 2.0": {5: (92, 96, 100, 407), 10: (83, 84, 98, 367)},
        "Dex-Net 2.1 (eps = 0.1)": {5: (91, 91, 100, 402), 10: (86, 89, 99, 380)},
        "Dex-Net 2.1 (eps = 0.5)": {5: (85, 89, 98, 376), 10: (66, 69, 96, 292)},
        "Dex-Net 2.1 (eps = 0.9)": {5: (94, 97, 100, 416), 10: (89, 93, 100, 394)},
    },
    "table3": {
        "Force Closure": {10: (64, None, 98, 321), 20: (50, None, 77, 251)},
        "Dex-Net 2.0": {10: (81, 88, 98, 358), 20: (70, 79, 97, 310)},
        "Dex-Net 2.1 (eps = 0.9)": {10: (85, 93, 100, 376), 20: (78, 86, 97, 345)},
    },
}
PAPER_TITLES = {
    "table2": "Table 2 (Basic objects, heaps of 5 x 20 trials and 10 x 10 trials)",
    "table3": "Table 3 (Typical objects, heaps of 10 and 20, 5 trials each)",
}


def paper_row_name(entry: dict, mapping: dict[str, str]) -> str | None:
    """The paper's row for a protocol policy entry (``{name, label, params}``), or None."""
    label = entry.get("label") or entry["name"]
    if label in mapping:
        return mapping[label]
    name = entry["name"]
    if name == "force-closure":
        return "Force Closure"
    if name == "dexnet-2.0":
        return "Dex-Net 2.0"
    if name == "dexnet-2.1":
        return f"Dex-Net 2.1 (eps = {float((entry.get('params') or {}).get('eps', 0.9)):.1f})"
    return None


def paper_values(table: str, row: str | None, condition: dict) -> dict | None:
    """The paper's cell for a protocol condition as metric name -> value (rates as fractions), or None
    when the paper has none."""
    count = (condition.get("heap") or {}).get("count")
    cell = PAPER_TABLES[table].get(row or "", {}).get(count)
    if cell is None:
        return None
    return {m.name: m.from_paper(v) for m, v in zip(PAPER_METRICS, cell, strict=True)}
