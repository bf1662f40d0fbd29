"""The parameter study's table (docs/findings/judges.md): per pair of runs of the same heaps, one
engine's as the reference and the other's as the candidate, a policy's success under each (force
closure by default), the mean absolute gap over all policies, and `benchbin agreement --ranking`'s
measures with their intervals.

    python -m bench.analysis.judge_study results/study "defaults=sapien,pybullet" \\
        "clip_to_table: true (both)=sapien-clip,pybullet-clip" ... [--policy "Force Closure"]

Each PAIR is ``LABEL=REFERENCE,CANDIDATE``, the two run folders under FOLDER.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from bench.figures import Figures, add_json_argument
from benchbin.report.judge_ranking import ranking_of_runs
from benchbin.results.frames import load_run


def _measure(m: dict, scale: float = 1.0, digits: int = 2) -> str:
    if m["value"] is None or not m["ci"]:
        return f"n/a ({m['reason']})"
    lo, hi = m["ci"]
    return f"{scale * m['value']:.{digits}f} [{scale * lo:.{digits}f}, {scale * hi:.{digits}f}]"


def row(folder: Path, label: str, ref: str, cand: str, policy: str) -> tuple[str, dict]:
    res = ranking_of_runs([load_run(folder / ref), load_run(folder / cand)], [ref, cand], 0)
    (cond,) = res["conditions"]
    (cmp,) = cond["comparisons"]
    values = {v["policy"]: v["values"] for v in cond["values"]}
    gap = sum(abs(v[ref] - v[cand]) for v in values.values()) / len(values)
    m, o = cmp["measures"], cmp["orderings"]
    line = (
        f"| {label} | {100 * values[policy][ref]:.1f} / {100 * values[policy][cand]:.1f} | {100 * gap:.1f} | "
        f"{_measure(m['pearson_r'])} | {_measure(m['kendall_tau_b'])} | {_measure(m['mmrv'], 100.0, 1)} | "
        f"{o['both_resolved']} of {o['pairs']} ({o['both_resolved_same_order']} same order) |"
    )
    return line, {"label": label, "reference": ref, "candidate": cand, "mean_gap": gap, "comparison": cmp}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folder", type=Path, help="the folder holding the runs")
    ap.add_argument("pairs", nargs="+", help="LABEL=REFERENCE,CANDIDATE")
    ap.add_argument("--policy", default="Force Closure", help="the policy whose two success rates are shown")
    add_json_argument(ap)
    args = ap.parse_args()
    with Figures(__spec__, args) as fig:
        print(
            f"| change | {args.policy}, reference / candidate (%) | mean gap over the policies (points) | "
            "Pearson r | Kendall τ_b | MMRV (points) | pairs both resolve |"
        )
        print("|---|---|---|---|---|---|---|")
        for pair in args.pairs:
            label, _, runs = pair.rpartition("=")
            ref, _, cand = runs.partition(",")
            line, record = row(args.folder, label, ref, cand, args.policy)
            print(line)
            fig.append("rows", record)


if __name__ == "__main__":
    main()
