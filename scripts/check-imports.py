#!/usr/bin/env python3
"""Checks that imports run one way inside every library crate: no circle among a crate's
top-level modules (`crate::a` used in `b` and `crate::b` in `a`, directly or through others).

A module's dependencies are the `crate::NAME` paths in its files (comments and doc comments
ignored); a directory module (`renderer/`) counts as one. Prints each circle with its edges and
exits 1 if there is any.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def graph(crate: Path) -> dict[str, set[str]]:
    src = crate / "src"
    g: dict[str, set[str]] = {}
    for f in src.rglob("*.rs"):
        parts = list(f.relative_to(src).with_suffix("").parts)
        if parts[-1] in ("mod", "lib", "main"):
            parts = parts[:-1]
        top = parts[0] if parts else "crate"
        code = "\n".join(l for l in f.read_text().splitlines() if not l.lstrip().startswith("//"))
        deps = set(re.findall(r"\bcrate::([a-z_0-9]+)", code))
        g.setdefault(top, set()).update(d for d in deps if d != top)
    return g


def circles(g: dict[str, set[str]]) -> list[list[str]]:
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in g.get(v, ()):
            if w not in g:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in list(g):
        if v not in index:
            visit(v)
    return out


def main() -> int:
    bad = 0
    crates = sorted(p for p in (ROOT / "crates").iterdir() if (p / "src" / "lib.rs").exists())
    for crate in crates:
        g = graph(crate)
        for comp in circles(g):
            bad += 1
            print(f"{crate.name}: import circle among {', '.join(comp)}")
            for m in comp:
                print(f"    {m} -> {', '.join(sorted(d for d in g[m] if d in comp))}")
    if bad:
        return 1
    print(f"imports: no circle inside any of {len(crates)} library crates")
    return 0


if __name__ == "__main__":
    sys.exit(main())
