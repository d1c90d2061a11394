"""Shared by the table-writing scripts: the machine a figure was measured on, and the marker blocks of docs/."""

from __future__ import annotations

import os
from pathlib import Path

from minav_core.machine import cpu_model

__all__ = ["cpu_model", "describe_machine", "publish", "replace_block"]


def describe_machine() -> str:
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    return f"{cpu_model()}, {os.cpu_count()} cores, load average {load} at the end"


def replace_block(path: Path, marker: str, text: str) -> None:
    """Replace what lies between `<!-- marker:begin -->` and `<!-- marker:end -->` in path."""
    begin, end = f"<!-- {marker}:begin -->", f"<!-- {marker}:end -->"
    doc = path.read_text()
    if begin not in doc or end not in doc:
        raise SystemExit(f"{path}: markers {begin} ... {end} not found")
    head, rest = doc.split(begin, 1)
    _, tail = rest.split(end, 1)
    path.write_text(f"{head}{begin}\n{text.rstrip()}\n{end}{tail}")


def publish(lines: list[str], out: Path, readme: Path | None, marker: str) -> None:
    """Write a results file (a title line, a blank line, then the body), put its body in the
    `marker` block of that markdown file (`readme`, e.g. docs/studies.md) when one is given, and print it."""
    text = "\n".join(lines)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    if readme:
        replace_block(readme, marker, "\n".join(lines[2:]))
    print(text)
