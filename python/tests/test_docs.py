"""The examples of docs/python.md, run as written: every ```python block, in order, in one
namespace, from the repository root (where the examples' paths start)."""

from __future__ import annotations

import os
import re
import time

from conftest import REPO

DOC = "docs/python.md"


def blocks(text: str) -> list[tuple[int, str]]:
    """(line, code) of each ```python block."""
    out = []
    for m in re.finditer(r"^```python\n(.*?)^```", text, re.S | re.M):
        out.append((text[: m.start()].count("\n") + 1, m.group(1)))
    return out


def test_docs_examples_run(monkeypatch, capsys):
    found = blocks((REPO / DOC).read_text())
    assert len(found) >= 4, f"{DOC} lost its examples"
    monkeypatch.chdir(REPO)
    namespace: dict = {"__name__": "docs_python"}
    # Each example's time is printed for docs/python.md's "Performance" section, not asserted.
    started = time.monotonic()
    timings = []
    for line, code in found:
        t = time.monotonic()
        exec(compile(code, f"{DOC}:{line}", "exec"), namespace)
        timings.append((line, time.monotonic() - t))
    total = time.monotonic() - started
    with capsys.disabled():
        print(f"\n{DOC}: " + ", ".join(f"line {l} {s:.1f} s" for l, s in timings) + f"; {total:.1f} s in all")
    # The run directory the last example opened is left as it was (its lock removed).
    assert not os.path.exists(REPO / "results" / "fig11" / ".lock")
