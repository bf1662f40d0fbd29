"""Build benchbin's wheels from this tree: the main wheel and one companion wheel per shipped
weights file. Every wheel stays under PyPI's default limit of 100 MB.

    python tools/build_wheels.py [--out dist] [--only main|weights]

The main wheel ``benchbin`` holds the code, the protocols and the model cards. A GQ-CNN's weights
are 35 MB, so the four of them together would pass the limit; each weights file goes instead into
a wheel of its own, ``benchbin-weights-<stem>``:

- the wheel has the same version as benchbin;
- its package ``benchbin_weights_<stem>`` holds the one file;
- it registers the file under the ``benchbin.weights`` entry point group, by the file's name.

A card finds its weights next to itself (a checkout) or through that entry point (a wheel's
install: ``benchbin/shipped.py``). Installing ``benchbin`` with the companion wheels of the models
a protocol uses is enough to run it outside the checkout.

Prints each wheel's path and size. Exits 1 when a wheel would pass the limit or lacks a file it
must hold.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LIMIT_BYTES = 100 * 1000 * 1000  # PyPI's default file size limit
WEIGHT_SUFFIXES = (".safetensors", ".skops")


def version() -> str:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]


def weights_files() -> list[Path]:
    return sorted(p for p in (ROOT / "models").iterdir() if p.suffix in WEIGHT_SUFFIXES)


def companion_name(weights: Path) -> tuple[str, str]:
    """(distribution name, package name) of the wheel that carries ``weights``."""
    stem = re.sub(r"[^a-z0-9]+", "-", weights.stem.lower()).strip("-")
    return f"benchbin-weights-{stem}", "benchbin_weights_" + stem.replace("-", "_")


def _wheel(project: Path, out: Path) -> Path:
    before = set(out.glob("*.whl"))
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(out), str(project)],
        check=True,
    )
    made = sorted(set(out.glob("*.whl")) - before, key=lambda p: p.stat().st_mtime)
    if not made:  # the same file name was there already and was replaced
        dist = project.name
        made = sorted(out.glob("*.whl"), key=lambda p: p.stat().st_mtime)
        if not made:
            raise SystemExit(f"pip made no wheel of {dist}")
    return made[-1]


def build_main(out: Path) -> Path:
    return _wheel(ROOT, out)


def build_companion(weights: Path, out: Path) -> Path:
    dist, pkg = companion_name(weights)
    with tempfile.TemporaryDirectory(prefix="benchbin-weights-") as tmp:
        stage = Path(tmp) / dist
        (stage / pkg).mkdir(parents=True)
        (stage / pkg / "__init__.py").write_text(
            f'"""{weights.name}, the weights of benchbin\'s {weights.stem} '
            'model (its card ships in the benchbin wheel)."""\n'
        )
        shutil.copy2(weights, stage / pkg / weights.name)
        (stage / "pyproject.toml").write_text(f"""[build-system]
requires = ["setuptools>=77", "wheel"]
build-backend = "setuptools.build_meta"

[project]
name = "{dist}"
version = "{version()}"
description = "The weights of benchbin's {weights.stem} model (its card ships in the benchbin wheel)"
requires-python = ">=3.10"
license = "MIT"

[project.entry-points."benchbin.weights"]
"{weights.name}" = "{pkg}"

[tool.setuptools]
packages = ["{pkg}"]
package-data = {{"{pkg}" = ["{weights.name}"]}}
""")
        return _wheel(stage, out)


def check(wheel: Path, must_hold: list[str]) -> list[str]:
    problems = []
    size = wheel.stat().st_size
    if size >= LIMIT_BYTES:
        problems.append(f"{wheel.name}: {size:,} bytes, over PyPI's default limit of {LIMIT_BYTES:,}")
    names = set(zipfile.ZipFile(wheel).namelist())
    problems += [f"{wheel.name}: lacks {n}" for n in must_hold if n not in names]
    return problems


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=str(ROOT / "dist"))
    ap.add_argument("--only", choices=["main", "weights"])
    args = ap.parse_args()
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    problems, built = [], []
    if args.only in (None, "main"):
        wheel = build_main(out)
        cards = [f"benchbin_models/{p.name}" for p in sorted((ROOT / "models").glob("*.json"))]
        protos = [f"benchbin_protocols/{p.name}" for p in sorted((ROOT / "protocols").glob("*.yaml"))]
        problems += check(wheel, cards + protos)
        built.append(wheel)
    if args.only in (None, "weights"):
        for weights in weights_files():
            _, pkg = companion_name(weights)
            wheel = build_companion(weights, out)
            problems += check(wheel, [f"{pkg}/{weights.name}"])
            built.append(wheel)
    for wheel in built:
        print(f"{wheel}  {wheel.stat().st_size / 1e6:.1f} MB")
    for p in problems:
        print(f"build_wheels: {p}", file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
