#!/usr/bin/env python3
"""brickcast against the files other libraries ship: every peer test file of a format brickcast
reads is converted with the CLI and, where it converts, compared voxel for voxel, shape and
spacing included, with the peer library's own reading. See conformance/README.md.

    conformance.py [--check] [--write-expected] [--only SUBSTRING]
"""

import argparse
import datetime
import os
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
import warnings
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

warnings.filterwarnings("ignore")

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))

import bcs  # noqa: E402
import generate  # noqa: E402
import peers  # noqa: E402

TIMEOUT_S = 60
# Each conversion runs under this address-space limit (RLIMIT_AS, through prlimit): an
# allocation sized from a corrupt header fails at once, the same on every machine, instead of
# taking the machine's memory and time. Every file here converts in far less.
AS_LIMIT = 1 << 30
ALLOCATION = re.compile(r"memory allocation|reserve memory|out of memory|capacity overflow|cannot allocate|failed to allocate", re.I)
MAX_BYTES = 200 * 1024 * 1024
DOC = REPO / "docs" / "conformance.md"
EXPECTED = HERE / "expected.toml"
FORMATS = ["NIfTI", "NRRD", "MetaImage", "TIFF", "DICOM", "Zarr"]

EXT = [
    (".nii.gz", "NIfTI"),
    (".nii", "NIfTI"),
    (".hdr", "NIfTI"),
    (".nrrd", "NRRD"),
    (".nhdr", "NRRD"),
    (".mha", "MetaImage"),
    (".mhd", "MetaImage"),
    (".tiff", "TIFF"),
    (".tif", "TIFF"),
    (".dcm", "DICOM"),
]


@dataclass
class Case:
    name: str  # stable id: "<peer>:<path relative to the peer's root>"
    peer: str  # the peer library that ships it (or wrote it) and reads it
    fmt: str
    root: Path  # conversions run here, with the input relative to it
    rel: str  # the input, relative to root
    series: list = None  # a DICOM series: its files
    size: int = 0
    feature: str = ""
    outcome: str = ""  # exact | rounded | refused | uncompared | skipped | FAILURE
    detail: str = ""
    notes: list = field(default_factory=list)


# ----------------------------------------------------------------------------- the files


def site_packages():
    import nibabel

    return Path(nibabel.__file__).resolve().parent.parent


def is_dicom_file(p):
    try:
        with open(p, "rb") as f:
            head = f.read(132)
        return len(head) == 132 and head[128:132] == b"DICM"
    except OSError:
        return False


def kind_of(p):
    n = p.name.lower()
    for ext, fmt in EXT:
        if n.endswith(ext):
            return fmt
    if "." not in n and is_dicom_file(p):
        return "DICOM"
    return None


def roots():
    """(peer, root, subdirectories searched) of every source of files."""
    sp = site_packages()
    return [
        ("nibabel", sp, ["nibabel"]),
        ("dipy", sp, ["dipy/data/files"]),
        ("scikit-image", sp, ["skimage/data"]),
        ("pydicom", sp, ["pydicom/data"]),
        ("pydicom-data", sp, ["data_store/data"]),
        ("ITK examples", Path("/usr/share/doc/insighttoolkit5-examples/examples"), ["Data"]),
        ("MRIcron", Path("/usr/share/mricron"), ["."]),
    ]


PEER_OF_FORMAT = {
    "NIfTI": "nibabel",
    "NRRD": "pynrrd",
    "MetaImage": "SimpleITK",
    "TIFF": "tifffile",
    "DICOM": "pydicom",
    "Zarr": "zarr",
}


def dicom_series_cases(peer, root, files):
    """Directories of ≥ 2 DICOM images of one series (and no other DICOM file): each also a case."""
    import pydicom

    by_dir = {}
    for f in files:
        by_dir.setdefault(f.parent, []).append(f)
    out = []
    for d, fs in sorted(by_dir.items()):
        if len(fs) < 2:
            continue
        uids = set()
        ok = True
        for f in fs:
            try:
                ds = pydicom.dcmread(str(f), stop_before_pixels=True)
            except Exception:
                ok = False
                break
            if "PixelData" not in ds and not ds.get("PixelData"):
                # stop_before_pixels drops PixelData: ask whether the image module is there.
                if "Rows" not in ds:
                    ok = False
                    break
            uids.add(str(ds.get("SeriesInstanceUID", "")))
        if ok and len(uids) == 1:
            rel = os.path.relpath(d, root)
            out.append(
                Case(f"{peer}:{rel}/", peer, "DICOM", root, rel, series=sorted(fs), size=sum(f.stat().st_size for f in fs))
            )
    return out


def enumerate_cases(gen_dir):
    cases = []
    seen = set()
    for peer, root, subs in roots():
        if not root.exists():
            continue
        dicoms = []
        for sub in subs:
            base = (root / sub).resolve()
            if not base.exists():
                continue
            for p in sorted(base.rglob("*")):
                if not p.is_file() or "__pycache__" in p.parts:
                    continue
                fmt = kind_of(p)
                if fmt is None:
                    continue
                real = p.resolve()
                if real in seen:
                    continue
                seen.add(real)
                rel = os.path.relpath(p, root)
                cases.append(Case(f"{peer}:{rel}", peer, fmt, root, rel, size=p.stat().st_size))
                if fmt == "DICOM":
                    dicoms.append(p)
        cases += dicom_series_cases(peer, root, dicoms)
    made = generate.generate(gen_dir)
    for writer, names in made.items():
        for n in names:
            p = Path(gen_dir) / writer / n
            fmt = "Zarr" if n.endswith(".zarr") else kind_of(p)
            size = sum(f.stat().st_size for f in p.rglob("*")) if p.is_dir() else p.stat().st_size
            cases.append(Case(f"written by {writer}:{n}", writer, fmt, Path(gen_dir), f"{writer}/{n}", size=size))
    return cases


# ------------------------------------------------------------------------- one conversion


def one_line(s, case, out_dir):
    """An error line with the machine's paths taken out."""
    s = s.replace(str(out_dir), "OUT").replace(str(case.root) + "/", "")
    s = re.sub(r"/\S*?brickcast-conformance-[A-Za-z0-9_]+/(alone|case)-[A-Za-z0-9_]+/", "", s)
    return re.sub(r"\.out\.bcs\.[A-Za-z0-9]+\.partial", ".out.bcs.XXXXXX.partial", s)


def convert(cli, case, work):
    """Runs `brickcast convert`; returns (store path or None); fills outcome on failure/refusal."""
    out_dir = Path(tempfile.mkdtemp(prefix="case-", dir=work))
    out = out_dir / "out.bcs"
    cwd, rel = case.root, case.rel
    if case.fmt == "DICOM" and not case.series:
        # brickcast reads the series a DICOM file belongs to from the files beside it: each file
        # is converted alone (a link to it in a directory of its own), so that its outcome is its
        # own; directories of a series are cases of their own.
        cwd = Path(tempfile.mkdtemp(prefix="alone-", dir=work))
        rel = Path(case.rel).name
        os.symlink(case.root / case.rel, cwd / rel)
    p = subprocess.Popen(
        ["prlimit", f"--as={AS_LIMIT}", "--", cli, "convert", rel, "-o", str(out)],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        stdin=subprocess.DEVNULL,
        text=True,
        errors="replace",
        start_new_session=True,
        env=dict(os.environ, RUST_BACKTRACE="0"),
    )
    try:
        _stdout, stderr = p.communicate(timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, 9)
        p.communicate()
        case.outcome, case.detail = "FAILURE", f"hang: no exit within {TIMEOUT_S} s"
        return None, out_dir
    left = sorted(x.name for x in out_dir.iterdir())
    if cwd != case.root:
        beside = sorted(x.name for x in cwd.iterdir() if x.name != rel)
        shutil.rmtree(cwd, ignore_errors=True)
        if beside:
            case.outcome, case.detail = "FAILURE", "a file appeared beside the input: " + ", ".join(beside)
            return None, out_dir
    errors = [line for line in stderr.splitlines() if line.startswith("brickcast: error:")]
    if p.returncode < 0:
        case.outcome = "FAILURE"
        case.detail = f"crash: killed by signal {-p.returncode}: " + one_line(stderr.strip().splitlines()[-1] if stderr.strip() else "", case, out_dir)
    elif p.returncode not in (0, 1) or "panicked" in stderr:
        case.outcome = "FAILURE"
        lines = stderr.strip().splitlines()
        panic = [i for i, line in enumerate(lines) if "panicked at" in line]
        if panic:
            i = panic[0]
            last = lines[i][lines[i].index("panicked at"):] + " " + (lines[i + 1] if i + 1 < len(lines) else "")
        else:
            last = lines[-1] if lines else ""
        case.detail = f"crash: exit {p.returncode}: " + one_line(last.strip(), case, out_dir)
    elif p.returncode == 1:
        if left:
            case.outcome, case.detail = "FAILURE", "refused but left behind: " + ", ".join(left)
        elif len(errors) != 1:
            case.outcome, case.detail = "FAILURE", f"exit 1 with {len(errors)} error lines: " + one_line(stderr.strip()[:300], case, out_dir)
        else:
            case.outcome = "refused"
            case.detail = one_line(errors[0][len("brickcast: error:") :].strip(), case, out_dir)
            if ALLOCATION.search(case.detail):
                case.outcome = "FAILURE"
                case.detail = (
                    "an allocation sized from the file's contents, refused only because the "
                    f"{AS_LIMIT >> 20} MiB address-space limit stopped it: " + case.detail
                )
    elif left != ["out.bcs"]:
        case.outcome, case.detail = "FAILURE", "converted but the output directory holds: " + ", ".join(left)
    else:
        return out, out_dir
    return None, out_dir


def describe(a):
    return f"{a:.9g}" if isinstance(a, float) else str(a)


def compare(case, meta, got, r):
    """Store (got, [z][y][x]) against the peer's reading (r.data, [x][y][z])."""
    got = np.transpose(got, (2, 1, 0))
    want = r.data
    if got.shape != want.shape:
        return "FAILURE", f"shape: brickcast {list(got.shape)}, {case.peer if case.peer in PEER_OF_FORMAT.values() else PEER_OF_FORMAT[case.fmt]} {list(want.shape)} (x, y, z)"
    a = got.astype(np.float64)
    with np.errstate(invalid="ignore", over="ignore"):
        b = np.asarray(want).astype(np.float64)
    same = (a == b) | (np.isnan(a) & np.isnan(b))
    outcome = "exact"
    if not same.all():
        if got.dtype == np.float32:
            with np.errstate(invalid="ignore", over="ignore"):
                b32 = b.astype(np.float32).astype(np.float64)
            same32 = (a == b32) | (np.isnan(a) & np.isnan(b32))
            if same32.all():
                outcome = "rounded"
        if outcome == "exact":
            bad = np.argwhere(~same)
            i = tuple(int(v) for v in bad[0])
            msg = (
                f"wrong voxels: {len(bad)} of {a.size} differ; first at (x, y, z) = {i}: "
                f"brickcast {describe(float(a[i]))} ({meta['dtype']}), peer {describe(float(b[i]))} ({np.asarray(want).dtype})"
            )
            if got.dtype == np.float32 and np.isfinite(b32[~same32]).all():
                # How far from the peer's values rounded to f32, in f32 units in the last place.
                g32, w32 = got[~same32], b32[~same32].astype(np.float32)
                ulps = np.abs(g32.view(np.int32).astype(np.int64) - w32.view(np.int32).astype(np.int64))
                msg += f"; {int((~same32).sum())} differ from the peer's values rounded to f32, by up to {int(ulps.max())} ulp"
            return "FAILURE", msg
    spacing = meta["spacing"]
    for ax, (s, w) in enumerate(zip(spacing, r.spacing)):
        if w is None:
            continue
        if not np.isclose(s, w, rtol=1e-6, atol=0):
            return "FAILURE", f"spacing: brickcast {[describe(float(v)) for v in spacing]}, peer {[None if v is None else describe(float(v)) for v in r.spacing]}"
    detail = f"{meta['dtype']}, {'×'.join(map(str, meta['dims']))}"
    if outcome == "rounded":
        detail += f"; equals the peer's {np.asarray(want).dtype} values rounded to float32"
    return outcome, detail


def peer_reading(case):
    r = peers.Reading()
    path = case.root / case.rel
    try:
        if case.series:
            peers.dicom_series(case.series, r)
        else:
            peers.READERS[case.fmt](path, r)
    except Exception as e:  # the peer cannot read it: a fact about the file, for the table
        msg = str(e).strip().splitlines()[0] if str(e).strip() else ""
        r.data = None
        r.notes.append(f"{type(e).__name__}: {msg}"[:200])
    return r


def run_case(cli, case, work):
    if case.size > MAX_BYTES:
        case.outcome, case.detail = "skipped", f"{case.size / 2**20:.0f} MB: over the {MAX_BYTES // 2**20} MB cap"
        return case
    r = peer_reading(case)
    case.feature = r.feature or (f"the peer cannot read it: {r.notes[-1]}" if r.notes else "?")
    store, out_dir = convert(cli, case, work)
    try:
        if store is None:
            return case
        try:
            meta = bcs.info(cli, store, TIMEOUT_S)
            got = bcs.read_level0(store, meta)
        except (bcs.StoreError, subprocess.TimeoutExpired, ValueError) as e:
            case.outcome, case.detail = "FAILURE", f"converted, but the store does not read back: {e}"
            return case
        if r.data is None:
            case.outcome = "uncompared"
            case.detail = f"{meta['dtype']}, {'×'.join(map(str, meta['dims']))}; the peer cannot read it: {r.notes[-1] if r.notes else '?'}"
            return case
        case.outcome, case.detail = compare(case, meta, got, r)
        case.notes += [n for n in r.notes]
        return case
    finally:
        shutil.rmtree(out_dir, ignore_errors=True)


# ------------------------------------------------------------------------------ the table

LABEL = {
    "exact": "converted exact",
    "rounded": "converted, rounded to f32",
    "uncompared": "converted, not compared",
    "refused": "refused",
    "skipped": "skipped",
    "FAILURE": "**FAILURE**",
}
ORDER = ["exact", "rounded", "uncompared", "refused", "skipped", "FAILURE"]


def md_escape(s):
    """Table-cell text: no pipes, no line breaks, and no code spans (scripts/check-docs.py
    takes every code span in docs/*.md for a name of this repository)."""
    return s.replace("|", "\\|").replace("\n", " ").replace("`", "'")


def reason_key(detail):
    """A refusal with its file-specific parts (paths, numbers) taken out, for counting."""
    s = re.sub(r"^[^:]*?(\.nii\.gz|\.nii|\.hdr|\.nrrd|\.nhdr|\.mha|\.mhd|\.tiff?|\.dcm|\.zarr|/)[^:]*: ", "", detail)
    s = re.sub(r"(?<![\w.])-?\d+(\.\d+)?(e-?\d+)?(?![\w])", "N", s)
    return s[:140]


def render_doc(cases, versions, generated_at, command):
    counts = Counter(c.outcome for c in cases)
    lines = [
        "# Conformance: the files other libraries ship",
        "",
        "Generated by `conformance/run.sh` (conformance/README.md); do not edit by hand.",
        "",
        f"- Command: `{command}`",
        f"- Date: {generated_at}",
        "- Peers: " + ", ".join(f"{k} {v}" for k, v in versions.items()),
        f"- Each file converted with `brickcast convert IN -o OUT.bcs` ({TIMEOUT_S} s limit), files over "
        f"{MAX_BYTES // 2**20} MB skipped; a converted store's level 0 is compared voxel for voxel, shape and "
        "spacing included, with the peer library's reading (nibabel `dataobj` with scaling, pydicom "
        "`pixel_array` with the modality LUT, pynrrd, SimpleITK, tifffile, zarr); axes beyond x, y, z "
        "(time, channels) at index 0.",
        "",
        "## Summary",
        "",
        "| outcome | files |",
        "|---|---:|",
    ]
    for o in ORDER:
        lines.append(f"| {LABEL[o]} | {counts.get(o, 0)} |")
    lines.append(f"| total | {len(cases)} |")
    lines += ["", "| format | " + " | ".join(LABEL[o] for o in ORDER) + " |", "|---|" + "---:|" * len(ORDER)]
    for fmt in FORMATS:
        fc = Counter(c.outcome for c in cases if c.fmt == fmt)
        lines.append(f"| {fmt} | " + " | ".join(str(fc.get(o, 0)) for o in ORDER) + " |")
    refusals = Counter(reason_key(c.detail) for c in cases if c.outcome == "refused")
    lines += ["", "## Most common refusals", "", "| files | reason (paths and numbers elided) |", "|---:|---|"]
    for reason, n in refusals.most_common(15):
        lines.append(f"| {n} | {md_escape(reason)} |")
    failures = [c for c in cases if c.outcome == "FAILURE"]
    lines += ["", "## Failures", ""]
    if failures:
        for c in failures:
            lines.append(f"- {md_escape(c.name)} ({md_escape(c.feature)}): {md_escape(c.detail)}")
    else:
        lines.append("None.")
    for fmt in FORMATS:
        fcs = [c for c in cases if c.fmt == fmt]
        if not fcs:
            continue
        lines += ["", f"## {fmt}", "", "| file | peer | feature | outcome |", "|---|---|---|---|"]
        for c in fcs:
            what = LABEL[c.outcome] + (f": {c.detail}" if c.detail else "")
            lines.append(f"| {md_escape(c.name.split(':', 1)[1])} | {c.peer} | {md_escape(c.feature)} | {md_escape(what)} |")
    return "\n".join(lines) + "\n"


def in_place_section(old):
    """The section conformance/in_place.py generates (run after this script by run.sh), kept
    as the table has it: that script rewrites and checks it."""
    m = re.search(r"<!-- in-place: .*?<!-- /in-place -->", old, re.S)
    return "\n" + m.group(0) + "\n" if m else ""


def strip_date(text):
    return re.sub(r"^- Date: .*$", "- Date: …", text, flags=re.M)


def versions():
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for p in ("nibabel", "pydicom", "pydicom-data", "dipy", "scikit-image", "pynrrd", "SimpleITK", "tifffile", "zarr", "numpy"):
        try:
            out[p] = version(p)
        except PackageNotFoundError:
            out[p] = "absent"
    for deb in ("insighttoolkit5-examples", "mricron-data"):
        r = subprocess.run(["dpkg-query", "-W", "-f=${Version}", deb], capture_output=True, text=True)
        out[deb] = r.stdout.strip() if r.returncode == 0 and r.stdout.strip() else "absent"
    return out


# -------------------------------------------------------------------------------- main


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true", help="fail when docs/conformance.md is not what this run generates (date aside); do not write it")
    ap.add_argument("--write-expected", action="store_true", help="add every file that converts now to conformance/expected.toml")
    ap.add_argument("--only", help="only the files whose name contains this, or of this format (NIfTI, DICOM, ...); docs/conformance.md is not written")
    ap.add_argument("--list", help="also write each file's outcome to this file (a TSV: outcome, name, feature, detail)")
    ap.add_argument("--jobs", type=int, default=max(1, min(4, os.cpu_count() or 1)))
    args = ap.parse_args()

    cli = os.environ.get("BRICKCAST_CLI") or str(Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target")) / "debug" / "brickcast")
    if not os.access(cli, os.X_OK):
        print(f"conformance: no brickcast binary at {cli} (build it, or set BRICKCAST_CLI)", file=sys.stderr)
        return 2
    work = Path(tempfile.mkdtemp(prefix="brickcast-conformance-"))
    try:
        gen = work / "generated"
        cases = enumerate_cases(gen)
        if args.only:
            cases = [c for c in cases if args.only in c.name or args.only == c.fmt]
        snapshot = {p: sorted(os.listdir(p)) for c in cases for p in {str(Path(c.root / c.rel).parent)}}
        with ThreadPoolExecutor(args.jobs) as ex:
            cases = list(ex.map(lambda c: run_case(cli, c, work), cases))
        # Nothing may appear beside the inputs (a temporary file of a conversion left behind).
        for d, before in sorted(snapshot.items()):
            after = sorted(os.listdir(d))
            new = sorted(set(after) - set(before))
            if new:
                for c in cases:
                    if str(Path(c.root / c.rel).parent) == d and c.outcome != "FAILURE":
                        c.outcome, c.detail = "FAILURE", "a file appeared beside the input: " + ", ".join(new)
                        break
    finally:
        shutil.rmtree(work, ignore_errors=True)

    expected = tomllib.loads(EXPECTED.read_text()) if EXPECTED.exists() else {}
    must = set(expected.get("must_convert", []))
    by_name = {c.name: c for c in cases}
    regressions = []
    known = set(expected.get("known_failures", []))
    for name in sorted(must - known):
        c = by_name.get(name)
        if c is None:
            if not args.only:
                regressions.append(f"{name}: listed in conformance/expected.toml but not found (is the peer installed?)")
        elif c.outcome not in ("exact", "rounded", "uncompared"):
            regressions.append(f"{name}: must convert, but {LABEL[c.outcome]}: {c.detail}")

    if args.list:
        Path(args.list).write_text("".join(f"{c.outcome}\t{c.name}\t{c.feature}\t{c.detail}\n" for c in cases))
    counts = Counter(c.outcome for c in cases)
    failures = [c for c in cases if c.outcome == "FAILURE" and c.name not in known]
    known_now = [c for c in cases if c.outcome == "FAILURE" and c.name in known]
    fixed = sorted(n for n in known if n in by_name and by_name[n].outcome != "FAILURE")
    if args.only:
        for c in cases:
            print(f"{LABEL[c.outcome].strip('*')}: {c.name} ({c.feature}): {c.detail}")
    for c in failures:
        print(f"FAILURE {c.name} ({c.feature}): {c.detail}")
    for c in known_now:
        print(f"known FAILURE (expected.toml known_failures) {c.name} ({c.feature}): {c.detail}")
    for n in fixed:
        print(f"FIXED {n}: now {LABEL[by_name[n].outcome]}; remove it from known_failures in conformance/expected.toml")
    for r in regressions:
        print(f"REGRESSION {r}")

    status = 0
    if not args.only:
        doc = render_doc(cases, versions(), datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"), "bash conformance/run.sh")
        doc += in_place_section(DOC.read_text() if DOC.exists() else "")
        if args.check:
            old = DOC.read_text() if DOC.exists() else ""
            if strip_date(old) != strip_date(doc):
                print("conformance: docs/conformance.md is out of date: run `bash conformance/run.sh` and commit it")
                status = 1
            else:
                print("conformance: docs/conformance.md is up to date")
        else:
            # Rewritten only when an outcome (or a peer's version) changed: a run that finds
            # what the committed table says leaves it, date included, as it is.
            old = DOC.read_text() if DOC.exists() else ""
            if strip_date(old) == strip_date(doc):
                print("conformance: docs/conformance.md is up to date (left as it is)")
            else:
                DOC.write_text(doc)
                print("conformance: docs/conformance.md CHANGED: rewritten; commit it")
    if args.write_expected:
        # Rotated files stay out: whether a rotated volume is converted in the index frame or
        # refused is still open (issue 19), and either answer is allowed.
        now = sorted(c.name for c in cases if c.outcome in ("exact", "rounded") and "rotated" not in c.feature)
        write_expected(sorted(must | set(now)), sorted(expected.get("known_failures", [])))
        print(f"conformance: conformance/expected.toml lists {len(must | set(now))} files")

    summary = ", ".join(f"{counts.get(o, 0)} {LABEL[o].strip('*')}" for o in ORDER)
    print(f"conformance: {len(cases)} files: {summary}")
    n_fail = len(failures) + len(regressions)
    if known_now:
        print(f"conformance: {len(known_now)} known failures (listed in conformance/expected.toml) do not fail the run")
    print(f"conformance: {len(cases) - len(failures) - len(known_now)} passed, {n_fail} failed")
    return 1 if n_fail else status


def write_expected(names, known=()):
    lines = [
        "# Files that must convert (exactly, or rounded to f32 where the store is f32): a refusal",
        "# or a failure of any of them fails the conformance suite. Names as in docs/conformance.md",
        "# (<peer>:<path under the peer's root>). `bash conformance/run.sh --write-expected` adds",
        "# every file that converts now; remove a line only with a reason in the commit.",
        "must_convert = [",
    ]
    lines += [f'  "{n}",' for n in names]
    lines.append("]")
    lines += [
        "",
        "# FAILUREs found by this suite and reported (issue 19), not fixed yet: each run prints",
        "# them and the table shows them, but while listed here they do not fail the run; a new",
        "# FAILURE does. A listed file that no longer fails is printed as FIXED: remove its line.",
        "known_failures = [",
    ]
    lines += [f'  "{n}",' for n in known]
    lines.append("]")
    EXPECTED.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    sys.exit(main())
