"""Shared helper of the benchmarks: replace one section of bench/RESULTS.md."""

from __future__ import annotations

import datetime
import os
import platform
import re
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "RESULTS.md"


def write_section(title: str, body: str) -> None:
    """Replace (or append) the ``## title`` section of RESULTS.md with ``body`` and a run stamp."""
    stamp = (
        f"_Run {datetime.date.today().isoformat()} on {platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}._"
    )
    section = f"## {title}\n\n{stamp}\n\n{body.strip()}\n"
    text = (
        RESULTS.read_text()
        if RESULTS.exists()
        else "# Benchmark results\n\nFigures written by the scripts in bench/; rerun them to refresh.\n"
    )
    pattern = re.compile(rf"^## {re.escape(title)}\n.*?(?=^## |\Z)", re.S | re.M)
    if pattern.search(text):
        text = pattern.sub(section + "\n", text)
    else:
        text = text.rstrip() + "\n\n" + section
    RESULTS.write_text(text)


def publish(title: str, body: str, *, write: bool = True) -> None:
    """Print a benchmark's section and, with ``write``, put it into RESULTS.md."""
    if write:
        write_section(title, body)
    print(body)
