"""Compare two runs of tools/same_seeds/run.sh: attempts (less timings and the random trial ids),
dataset files (less the manifest, which holds the protocol and its hash), trained weights and the
training curve. Prints one line per check; exits 1 when one differs."""

import hashlib
import json
import sys
from pathlib import Path

import torch
from safetensors.torch import load_file

old, new = Path(sys.argv[1]), Path(sys.argv[2])
VOLATILE = {"trial_uid", "started", "finished", "time", "timing"}


def strip(r):
    return {
        k: (strip(v) if isinstance(v, dict) else v) for k, v in r.items() if k not in VOLATILE and not k.endswith("_s")
    }


def rows(p):
    return [strip(json.loads(line)) for line in p.read_text().splitlines() if line.strip()]


ok = True
a, b = rows(old / "qs" / "attempts.jsonl"), rows(new / "qs" / "attempts.jsonl")
same = a == b
ok &= same
print(f"quickstart: {len(a)} attempts before, {len(b)} after; identical less timings and trial ids: {same}")
for ds in ("tiny-ds", "tiny-ds21"):

    def files(root):
        return {
            str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*"))
            if p.is_file() and p.name != "manifest.json"
        }

    fa, fb = files(old / ds), files(new / ds)
    ok &= fa == fb
    print(f"{ds}: {len(fa)} files before, {len(fb)} after; identical bytes: {fa == fb}")
wa = load_file(str(old / "models" / "same-seeds-gqcnn.safetensors"))
wb = load_file(str(new / "models" / "same-seeds-gqcnn.safetensors"))
same_w = sorted(wa) == sorted(wb) and all(torch.equal(wa[k], wb[k]) for k in wa)
ca = json.loads((old / "tiny-train" / "train.json").read_text())["curve"]
cb = json.loads((new / "tiny-train" / "train.json").read_text())["curve"]
same_c = [(e["train_loss"], e["val_loss"], e["val_accuracy"]) for e in ca] == [
    (e["train_loss"], e["val_loss"], e["val_accuracy"]) for e in cb
]
ok &= same_w and same_c
acc = cb[-1]["val_accuracy"]
print(f"training: {len(wa)} tensors identical: {same_w}; curve identical: {same_c} (val accuracy {acc})")
sys.exit(0 if ok else 1)
