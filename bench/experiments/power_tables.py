"""Type I error and power of the report's exact paired test, with and without Holm, and the trials
``benchbin power`` asks for before (normal approximation) and after (the exact test under Holm).

    python -m bench.experiments.power_tables [--draws 2000] [--seed 7] [--json PATH]

Each simulated comparison has n normal paired differences (mean ``effect`` sd, sd 1: the sign-flip
test is scale-free) tested by the sign-flip test of their sum (``benchbin.report.power.sign_flip_p``:
every flip enumerated up to 12 pairs, the normal limit of the sign-flip distribution above, marked
"limit"). A family of m comparisons is m independent ones, corrected by Holm
(``benchbin.report.stats.holm``): the type I error is the chance that any null one is rejected;
the power is the chance that the one with an effect is rejected while the m - 1 others are null.
docs/findings/statistics.md holds the tables.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from bench.figures import Figures, add_json_argument
from benchbin.report.power import EXACT_PAIRS, normal_trials_needed, sign_flip_p, trials_needed
from benchbin.report.stats import holm

PAIRS = range(4, 21)
FAMILIES = (1, 2, 3, 4, 5)
ALPHA = 0.05


def _family_p(rng, n: int, m: int, effect: float, draws: int) -> np.ndarray:
    """(draws, m) Holm-adjusted p-values; column 0 has the effect, the others are null."""
    d = rng.standard_normal((draws, m, n))
    d[:, 0] += effect
    p = sign_flip_p(d.reshape(draws * m, n)).reshape(draws, m)
    return p if m == 1 else np.array([holm(list(row)) for row in p])


def rejection_table(rng, effect: float, draws: int, any_rejected: bool) -> list[dict]:
    rows = []
    for n in PAIRS:
        row = {"pairs": n, "method": "exact" if n <= EXACT_PAIRS else "limit"}
        for m in FAMILIES:
            adj = _family_p(rng, n, m, effect, draws)
            hit = (adj <= ALPHA).any(axis=1) if any_rejected else adj[:, 0] <= ALPHA
            row[f"m={m}"] = float(hit.mean())
        rows.append(row)
    return rows


def simulated_holm_power(rng, n: int, effect: float, family: int, draws: int) -> float:
    if math.isinf(effect):
        return float(n >= 1 and 2.0 ** (1 - n) * family <= ALPHA)
    return float((_family_p(rng, n, family, effect, draws)[:, 0] <= ALPHA).mean())


def before_after(rng, draws: int) -> list[dict]:
    rows = []
    for family in (1, 4):
        for effect in (0.3, 0.5, 0.8, 1.0, 1.5, 2.0, 3.0, math.inf):
            sd, delta = (0.0, 0.3) if math.isinf(effect) else (1.0, effect)
            old = normal_trials_needed(sd, delta, ALPHA, 0.8)
            new = trials_needed(sd, delta, ALPHA, 0.8, family)
            rows.append(
                {
                    "effect_sd": "sd 0" if math.isinf(effect) else effect,
                    "holm_family": family,
                    "old_n": old,
                    "power_at_old_n": simulated_holm_power(rng, old, effect, family, draws),
                    "new_n": new,
                    "power_at_new_n": simulated_holm_power(rng, new, effect, family, draws),
                }
            )
    return rows


def _print(title: str, rows: list[dict]) -> None:
    print(f"\n{title}")
    keys = list(rows[0])
    print("| " + " | ".join(keys) + " |")
    print("|" + "---|" * len(keys))
    for r in rows:
        print("| " + " | ".join(f"{v:.3f}" if isinstance(v, float) else str(v) for v in r.values()) + " |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=2000, help="simulated experiments per cell (default 2000)")
    ap.add_argument("--seed", type=int, default=7, help="seed of the simulation (default 7)")
    add_json_argument(ap)
    args = ap.parse_args(argv)
    with Figures(__spec__, args) as fig:
        rng = np.random.default_rng(args.seed)
        tables = {
            "type I error (any of m null comparisons rejected, Holm over m)": rejection_table(
                rng, 0.0, args.draws, True
            ),
            "power at effect 1.0 sd (the comparison with the effect rejected, m - 1 null, Holm over m)": (
                rejection_table(rng, 1.0, args.draws, False)
            ),
            "power at effect 0.5 sd (the comparison with the effect rejected, m - 1 null, Holm over m)": (
                rejection_table(rng, 0.5, args.draws, False)
            ),
            "trials_needed at 80 % power, alpha 0.05: the old normal approximation's n and the simulated "
            "power of the exact test under Holm there, against the new n": before_after(rng, args.draws),
        }
        for key, (title, rows) in zip(("type1", "power_1sd", "power_05sd", "trials_needed"), tables.items()):
            _print(title, rows)
            fig[key] = rows
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
