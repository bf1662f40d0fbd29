"""Write the generated reference pages under docs/reference/ (protocol.md, cli.md, api.md).

    python tools/gen_docs.py              write them
    python tools/gen_docs.py --check      exit 1 naming each page that is stale (differs, is missing,
                                          or is under docs/reference/ without being generated)
    python tools/gen_docs.py --out DIR    write them to DIR instead (with --check: compare with DIR)

Standard library and benchbin only; the output depends on the code, not on the machine.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "docs" / "reference"
sys.path[:0] = [str(ROOT), str(ROOT / "tools")]  # this checkout's benchbin, and docgen beside this file

from docgen import GenerationError  # noqa: E402
from docgen.api_page import api_page  # noqa: E402
from docgen.cli_page import cli_page  # noqa: E402
from docgen.protocol_page import protocol_page  # noqa: E402


def pages() -> tuple[dict[str, str], list[str]]:
    """{file name: text} and a line per page saying what it covers."""
    protocol, counts = protocol_page()
    cli, (commands, options) = cli_page()
    api, objects = api_page()
    about = [
        counts.describe(),
        f"cli.md: {commands} commands, {options} arguments",
        f"api.md: {objects} objects (rendered by mkdocstrings)",
    ]
    return {"protocol.md": protocol, "cli.md": cli, "api.md": api}, about


def _shown(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(ROOT))
    except ValueError:
        return str(path)


def stale(generated: dict[str, str], folder: Path) -> list[str]:
    """'<path> (why)' for each page in ``folder`` that is not what the generator writes."""
    out = []
    for name, text in generated.items():
        path = folder / name
        if not path.is_file():
            out.append(f"{_shown(path)} (missing)")
        elif path.read_text(encoding="utf-8") != text:
            out.append(f"{_shown(path)} (out of date)")
    if folder.is_dir():
        out += [
            f"{_shown(p)} (not generated: remove it, or generate it in tools/gen_docs.py)"
            for p in sorted(folder.iterdir())
            if p.is_file() and p.name not in generated
        ]
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="tools/gen_docs.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="compare instead of writing; exit 1 when a page is stale")
    ap.add_argument("--out", type=Path, default=REFERENCE, help="folder of the pages (default docs/reference)")
    args = ap.parse_args(argv)
    try:
        generated, about = pages()
    except GenerationError as exc:
        print(f"gen_docs: error: {exc}", file=sys.stderr)
        return 2
    if args.check:
        problems = stale(generated, args.out)
        for line in problems:
            print(f"gen_docs: stale: {line}", file=sys.stderr)
        if problems:
            print("gen_docs: run `python tools/gen_docs.py` to regenerate the reference pages", file=sys.stderr)
            return 1
        print(f"gen_docs: {len(generated)} pages in {_shown(args.out)} are up to date")
        return 0
    args.out.mkdir(parents=True, exist_ok=True)
    for name, text in generated.items():
        (args.out / name).write_text(text, encoding="utf-8")
    for line in about:
        print(f"gen_docs: {line}")
    print(f"gen_docs: wrote {', '.join(generated)} to {_shown(args.out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
