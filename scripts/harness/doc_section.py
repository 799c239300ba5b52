"""Rewrites one generated section of a Markdown page (README.md or a docs/ page) in place, between its begin and end markers, so
benchmark scripts keep their tables current without touching the prose around them."""
from pathlib import Path

from harness.paths import ROOT


def update_section(begin: str, end: str, md: str, path: Path = ROOT / "README.md") -> None:
    text = path.read_text()
    if begin not in text:
        raise SystemExit(f"{path.name} has no {begin} ... {end} section to update")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    path.write_text(head + begin + "\n" + md + end + tail)
