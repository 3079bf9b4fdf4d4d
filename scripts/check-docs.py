#!/usr/bin/env python3
"""Checks that the files and Rust items that ARCHITECTURE.md and docs/*.md name still exist.

Names are taken from `code spans`:
  * a path or file name (`crates/exec/src/job.rs`, `renderer/cache.rs`, `app.js`): some file
    of the repository must end with it;
  * a Rust type or item in CamelCase (`FrameSpec`, `Renderer::render`, `MmapChoice::auto`):
    a `struct`, `enum`, `trait`, `type`, variant or `fn` of that name must be defined in the
    Rust sources (for `A::b`, both `A` and `b`).
All-caps words (`SIGBUS`, `PNG`), flags, shell commands and JSON are not names. Prints every
stale name with the file and line that names it; exits 1 if there is any.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOCS = [ROOT / "ARCHITECTURE.md", *sorted((ROOT / "docs").glob("*.md"))]
FILE_EXT = (".rs", ".md", ".py", ".pyi", ".js", ".mjs", ".sh", ".toml", ".html", ".css", ".json", ".tf")
# Names in the docs that are not ours to define (std, crates we use, other projects).
FOREIGN = {
    "Vec", "Option", "Result", "Arc", "Mutex", "Condvar", "Box", "String", "HashMap", "BTreeMap",
    "File", "Path", "PathBuf", "Duration", "Instant", "AtomicBool", "Ordering", "Send", "Sync",
    "Drop", "Iterator", "Read", "Write", "Seek", "Default", "Clone", "Debug", "Display", "Error",
    "Ok", "Err", "Some", "None", "JoinHandle", "Receiver", "Sender", "Notify", "Semaphore",
    "ServeDir", "WebSocket", "Bytes", "Cow", "RwLock", "OnceLock", "NonNull", "PhantomData",
    "ThreadPool", "Scope", "Value", "Deserialize", "Serialize", "ProgressBar", "Command",
    # HTTP headers and DICOM attributes.
    "Host", "Origin", "Offset", "ImagePositionPatient",
    # Header fields of the input formats (MetaImage).
    "TransformMatrix", "ElementType", "ElementDataFile",
}
# Files named in the docs that live outside the repository (the shared data).
EXTERNAL = {"volumes.json", "zarr.json", ".zarray", ".zgroup"}


def tracked_files() -> list[str]:
    out = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT,
                         capture_output=True, text=True, check=True).stdout
    return [l for l in out.splitlines() if l]


def rust_items(files: list[str]) -> set[str]:
    names: set[str] = set()
    python_class = re.compile(r"^class\s+([A-Za-z_][A-Za-z0-9_]*)", re.M)
    for f in files:
        if f.endswith((".py", ".pyi")):
            names.update(python_class.findall((ROOT / f).read_text(errors="replace")))
    # Python's built-in exceptions the docs name.
    names.update({"ValueError", "TypeError", "OSError", "FileNotFoundError", "KeyboardInterrupt",
                  "MemoryError", "RuntimeError"})
    item = re.compile(r"\b(?:struct|enum|trait|type|fn|const|static|mod|macro_rules!)\s+([A-Za-z_][A-Za-z0-9_]*)")
    variant = re.compile(r"^\s*([A-Z][A-Za-z0-9]*)\s*(?:[({,]|$)")
    for f in files:
        if not f.endswith(".rs"):
            continue
        try:
            text = (ROOT / f).read_text(errors="replace")
        except OSError:
            continue
        names.update(item.findall(text))
        for line in text.splitlines():
            m = variant.match(line)
            if m:
                names.add(m.group(1))
    return names


def main() -> int:
    files = tracked_files()
    items = rust_items(files)
    stale = []
    span = re.compile(r"`([^`\n]+)`")
    for doc in DOCS:
        fenced = False
        for n, line in enumerate(doc.read_text().splitlines(), 1):
            if line.lstrip().startswith("```"):
                fenced = not fenced
                continue
            if fenced:
                continue
            for s in span.findall(line):
                s = s.strip()
                if " " in s or "://" in s or s in EXTERNAL or s.startswith(("-", "$", "{", "[", "<", "http", "/", "~", ".")):
                    continue
                if s.endswith(FILE_EXT) or (s.endswith("/") and "/" in s[:-1]):
                    name = s.rstrip("/")
                    if "*" in name or "NAME" in name or "LEVEL" in name:
                        continue
                    if not any(f == name or f.endswith("/" + name) or f.startswith(name + "/")
                               or ("/" + name + "/") in ("/" + f) for f in files):
                        stale.append(f"{doc.relative_to(ROOT)}:{n}: no file `{s}`")
                    continue
                m = re.fullmatch(r"([A-Z][A-Za-z0-9]*[a-z][A-Za-z0-9]*)((?:::[A-Za-z_][A-Za-z0-9_]*)*)(?:\(\))?", s)
                if not m:
                    continue
                parts = [m.group(1)] + [p for p in m.group(2).split("::") if p]
                for p in parts:
                    if p not in items and p not in FOREIGN:
                        stale.append(f"{doc.relative_to(ROOT)}:{n}: no Rust item `{p}` (in `{s}`)")
    for s in stale:
        print(s)
    if stale:
        print(f"{len(stale)} stale names in ARCHITECTURE.md and docs/*.md", file=sys.stderr)
        return 1
    print(f"docs: every file and Rust item named in {len(DOCS)} documents exists")
    return 0


if __name__ == "__main__":
    sys.exit(main())
