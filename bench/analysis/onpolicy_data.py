"""What a Dex-Net 2.1 dataset's executed actions say, and how well GQ-CNNs rank them.

    python -m bench.analysis.onpolicy_data DATASET [--train-protocol P --cards CARD,CARD,...]

For the dataset's executed actions (not its image candidates): how many there are and how many
succeeded, the success rate of a rollout's first action, of actions after a success and after a
failure, overall and by the heap's friction (``report.agreement.friction_bin``). With
``--train-protocol`` (a training protocol reading this dataset) and ``--cards``: each GQ-CNN's
accuracy and AP on that protocol's validation split, on all its rows and on its executed actions
alone (for an on-policy dataset, the rolled-out policy's own choices on held-out states), with the
mean q of the successful and the failed actions.
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

import numpy as np

from bench.figures import Figures, add_json_argument


def history(ix) -> None:
    from benchbin.report.agreement import friction_bin

    acts = ix[~ix.image_grasp] if "image_grasp" in ix else ix
    acts = acts.sort_values(["rollout", "step"])
    print(
        f"executed actions: {len(acts)}, {100 * acts.label.mean():.1f} % successful; "
        f"image candidates: {len(ix) - len(acts)}, {100 * ix.label[ix.index.difference(acts.index)].mean():.1f} %"
    )
    prev = acts.groupby("rollout").label.shift(1)
    kind = np.where(prev.isna(), "first", np.where(prev == 1, "after a success", "after a failure"))
    overall, by_mu = defaultdict(list), defaultdict(lambda: defaultdict(list))
    for k, mu, y in zip(kind, acts.friction, acts.label):
        overall[k].append(y)
        by_mu[friction_bin(float(mu))][k].append(y)

    def line(d):
        return ", ".join(f"{k} {100 * np.mean(d[k]):.1f} % ({len(d[k])})" for k in sorted(d))

    print("  by history: " + line(overall))
    for b in sorted(by_mu):
        print(f"  mu {b}: " + line(by_mu[b]))


def scores(ds, train_protocol: str, cards: list[str]) -> None:
    from sklearn.metrics import average_precision_score

    from benchbin.learn.card import load_model
    from benchbin.learn.infer import Scorer
    from benchbin.kinds.train_inputs import split_rows
    from benchbin.protocol import load_protocol

    p = load_protocol(train_protocol)
    _, val = split_rows(ds, p.train, p.seed)
    acts = val[~ds.index.image_grasp.to_numpy()[val]] if "image_grasp" in ds.index else val
    for name, rows in (("validation split", val), ("its executed actions", acts)):
        a = ds.arrays(rows)
        y = a["label"]
        print(f"{name}: {len(y)} rows, {100 * y.mean():.1f} % positive")
        for card in cards:
            q = Scorer(load_model(card)).predict(a["crops"], a["depth_m"])
            print(
                f"  {Path(card).name}: accuracy {100 * np.mean((q >= 0.5) == (y == 1)):.1f} %, "
                f"AP {average_precision_score(y, q):.3f}, mean q {q[y == 1].mean():.2f} (successes) / "
                f"{q[y == 0].mean():.2f} (failures)"
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dataset")
    ap.add_argument("--train-protocol")
    ap.add_argument("--cards", default="")
    add_json_argument(ap)
    args = ap.parse_args()
    with Figures(__spec__, args):  # the figures are the printed lines (the record's "output")
        measure(args)


def measure(args) -> None:
    import torch

    torch.set_num_threads(1)
    from benchbin.dataset.reader import Dataset

    ds = Dataset.open(args.dataset)
    history(ds.index)
    if args.train_protocol and args.cards:
        scores(ds, args.train_protocol, args.cards.split(","))


if __name__ == "__main__":
    main()
