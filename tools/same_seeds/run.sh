#!/usr/bin/env bash
# Same seeds, same results? Runs the quickstart, two small dataset protocols (Dex-Net 2.0 and 2.1)
# and a small training protocol with the code of BASE (a git revision) and with the working tree,
# then compares attempts, dataset files and trained weights (compare.py).
#   bash tools/same_seeds/run.sh BASE [OUT]        (OUT: /tmp/same-seeds)
# BASE runs from a git worktree in its own virtual environment that sees this checkout's
# installed packages (.venv) but imports BASE's benchbin. The protocols here say `benchbin: 1`;
# for the working tree they are given `benchbin: 2` when BASE predates protocol versions (its
# version 1 is today's version 2: the same defaults).
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
base="$1"; out="${2:-/tmp/same-seeds}"; here="$root/tools/same_seeds"
rm -rf "$out"; mkdir -p "$out"
git -C "$root" worktree prune
git -C "$root" worktree add -q --detach "$out/base-tree" "$base"
python3 -m venv "$out/base-venv"
site="$("$root/.venv/bin/python" -c 'import site; print(site.getsitepackages()[0])')"
echo "$site" > "$("$out/base-venv/bin/python" -c 'import site; print(site.getsitepackages()[0])')/zz_checkout.pth"
"$out/base-venv/bin/python" -m pip install -q --no-deps -e "$out/base-tree"
# BASE predates protocol versions when it has no benchbin/versions.py
if [ -f "$out/base-tree/benchbin/versions.py" ]; then base_versions=several; else base_versions=1; fi
export BENCHBIN_CACHE="$out/cache"
for which in base new; do
  if [ $which = base ]; then tree="$out/base-tree"; bb="$out/base-venv/bin/benchbin"; v=1
  else tree="$root"; bb="$root/.venv/bin/benchbin"; v=$([ "$base_versions" = 1 ] && echo 2 || echo 1); fi
  o="$out/$which"; mkdir -p "$o"
  (cd "$tree" && /usr/bin/time -f "$which quickstart %e s" "$bb" run protocols/quickstart.yaml --out "$o/qs" --workers 1 --no-progress > "$o/qs.log" 2>&1)
  for p in tiny-ds tiny-ds21 tiny-train; do
    sed "s#OUT#$o#g; s#benchbin: 1#benchbin: $v#" "$here/$p.yaml" > "$o/$p.yaml"
  done
  for p in tiny-ds tiny-ds21 tiny-train; do
    (cd "$tree" && /usr/bin/time -f "$which $p %e s" "$bb" run "$o/$p.yaml" --out "$o/$p" --workers 1 --no-progress >> "$o/runs.log" 2>&1)
  done
done
"$root/.venv/bin/python" "$here/compare.py" "$out/base" "$out/new"
git -C "$root" worktree remove --force "$out/base-tree"
