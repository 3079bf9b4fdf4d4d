#!/usr/bin/env python3
"""Peer comparison: brickcast vs VTK's vtkFixedPointVolumeRayCastMapper.

Same volumes, image size, views, orthographic camera, linear transfer function, sample
distance (1 voxel), opacity unit distance (1), no shading and thread count on both sides.
Measures

  * memory-resident render time: VTK `renWin.Render()` (after a warm-up render) vs brickcast
    `render --mode conventional` `render_s`;
  * end-to-end time from a cold file: VTK numpy.fromfile -> vtkImageData -> fresh mapper ->
    Render -> frame read back, with the raw file evicted from the page cache first, vs
    brickcast `render --cold --mode data` `total_s`;
  * the mean absolute difference of the two 8-bit grey images.

Run through `bench/peers/run.sh` (it makes the virtual environment and picks the offscreen
OpenGL backend). Writes `bench/peers/out/results.json`.
"""

import argparse
import ctypes
import json
import mmap
import os
import platform
import shutil
import statistics
import struct
import subprocess
import sys
import time

import numpy as np
import vtk
from vtk.util import numpy_support as ns

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, "..", ".."))

DTYPES = {1: ("u8", np.dtype("<u1")), 2: ("u16", np.dtype("<u2")),
          3: ("i16", np.dtype("<i2")), 4: ("f32", np.dtype("<f4"))}
RAW_DTYPES = {"uint8": "u8", "uint16": "u16", "int16": "i16", "float32": "f32"}


# --------------------------------------------------------------------------------------------
# Small helpers


def log(*a):
    print(*a, flush=True)


def summary(xs):
    xs = list(xs)
    return {"median": statistics.median(xs), "min": min(xs), "max": max(xs), "n": len(xs),
            "runs": xs}


def fmt(s, unit="s"):
    if unit == "s":
        return f"{s['median']:.4f} s [{s['min']:.4f}–{s['max']:.4f}]"
    return f"{s['median']:.2f}x [{s['min']:.2f}–{s['max']:.2f}]"


def machine_info():
    cpu = platform.processor() or "?"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    mem = None
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemTotal:"):
                    mem = int(line.split()[1]) * 1024
                    break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "memory_bytes": mem,
            "loadavg_at_start": list(os.getloadavg()),
            "memory_gib": round(mem / 2**30, 1) if mem else None,
            "kernel": platform.release(), "python": platform.python_version()}


# --------------------------------------------------------------------------------------------
# Page cache: eviction and residency (the same method brickcast's --cold uses)

_libc = ctypes.CDLL(None, use_errno=True)
_libc.mmap.restype = ctypes.c_void_p
_libc.mmap.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int, ctypes.c_int,
                       ctypes.c_int, ctypes.c_long]
_libc.munmap.argtypes = [ctypes.c_void_p, ctypes.c_size_t]
_libc.mincore.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p]


def resident_pages(path):
    """(resident, total) pages of `path` in the page cache, via mmap + mincore."""
    size = os.path.getsize(path)
    page = mmap.PAGESIZE
    total = (size + page - 1) // page
    if size == 0:
        return 0, 0
    fd = os.open(path, os.O_RDONLY)
    try:
        addr = _libc.mmap(None, size, mmap.PROT_READ, mmap.MAP_SHARED, fd, 0)
        if addr in (None, ctypes.c_void_p(-1).value):
            raise OSError(ctypes.get_errno(), "mmap failed")
        try:
            vec = (ctypes.c_ubyte * total)()
            if _libc.mincore(addr, size, vec) != 0:
                raise OSError(ctypes.get_errno(), "mincore failed")
            resident = sum(v & 1 for v in vec)
        finally:
            _libc.munmap(addr, size)
    finally:
        os.close(fd)
    return resident, total


def evict(path):
    """fsync + posix_fadvise(DONTNEED); returns residency before and after."""
    before = resident_pages(path)
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
        os.posix_fadvise(fd, 0, 0, os.POSIX_FADV_DONTNEED)
    finally:
        os.close(fd)
    after = resident_pages(path)
    return before, after


# --------------------------------------------------------------------------------------------
# brickcast stores (docs/format.md)


def read_header(path):
    with open(path, "rb") as f:
        h = f.read(256)
    if h[:8] != b"BRICKCST":
        raise ValueError(f"{path}: not a brickcast store")
    version, = struct.unpack_from("<I", h, 8)
    if version not in (1, 2):
        raise ValueError(f"{path}: store version {version}, this script reads versions 1 and 2")
    nx, ny, nz = struct.unpack_from("<3Q", h, 16)
    vt, halo = struct.unpack_from("<BB", h, 40)
    brick, = struct.unpack_from("<I", h, 44)
    sx, sy, sz = struct.unpack_from("<3d", h, 48)
    vmin, vmax = struct.unpack_from("<2d", h, 96)
    count, index_offset, data_offset, data_bytes = struct.unpack_from("<4Q", h, 112)
    return {"dims": (nx, ny, nz), "voxel_type": vt, "dtype": DTYPES[vt][0], "halo": halo,
            "brick": brick, "spacing": (sx, sy, sz), "vmin": vmin, "vmax": vmax,
            "brick_count": count, "index_offset": index_offset, "data_offset": data_offset}


def store_to_raw(store, raw):
    """Reassemble the voxels of a store (the bricks' cores) into a raw file, x fastest."""
    hd = read_header(store)
    nx, ny, nz = hd["dims"]
    K, h = hd["brick"], hd["halo"]
    dt = DTYPES[hd["voxel_type"]][1]
    nb = [(n + K - 1) // K for n in (nx, ny, nz)]
    vol = np.empty((nz, ny, nx), dtype=dt)
    with open(store, "rb") as f:
        f.seek(hd["index_offset"])
        index = f.read(40 * hd["brick_count"])
        # Level 0's bricks come first in the index (docs/format.md § Levels).
        for i in range(nb[0] * nb[1] * nb[2]):
            off, length = struct.unpack_from("<2Q", index, 40 * i)
            bx = i % nb[0]
            by = (i // nb[0]) % nb[1]
            bz = i // (nb[0] * nb[1])
            core = [min(K, n - b * K) for n, b in zip((nx, ny, nz), (bx, by, bz))]
            px, py, pz = (c + 2 * h for c in core)
            f.seek(off)
            b = np.frombuffer(f.read(length), dtype=dt).reshape(pz, py, px)
            vol[bz * K:bz * K + core[2], by * K:by * K + core[1], bx * K:bx * K + core[0]] = \
                b[h:h + core[2], h:h + core[1], h:h + core[0]]
    tmp = raw + ".partial"
    vol.tofile(tmp)
    os.replace(tmp, raw)
    return hd


# --------------------------------------------------------------------------------------------
# brickcast runs


def brickcast_render(bc, store, view, threads, png, stats_json, mode, cold=False, tf_range=None,
                     kernel="auto"):
    cmd = [bc, "render", store, "-o", png, "--view", view, "--size", "512x512",
           "--threads", str(threads), "--mode", mode, "--stats-json", stats_json,
           "--kernel", kernel]
    if tf_range is not None:
        cmd += ["--tf-range", f"{tf_range[0]!r},{tf_range[1]!r}"]
    if cold:
        cmd.append("--cold")
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{p.stderr}")
    with open(stats_json) as f:
        st = json.load(f)
    cold_line = next((l for l in p.stderr.splitlines() if l.startswith("cold:")), None)
    return st, cold_line


# --------------------------------------------------------------------------------------------
# VTK


class VtkRenderer:
    def __init__(self, threads, size=512):
        vtk.vtkMultiThreader.SetGlobalMaximumNumberOfThreads(threads)
        vtk.vtkMultiThreader.SetGlobalDefaultNumberOfThreads(threads)
        try:
            vtk.vtkSMPTools.Initialize(threads)
        except Exception:
            pass
        self.threads = threads
        self.size = size
        self.ren = vtk.vtkRenderer()
        self.ren.SetBackground(0, 0, 0)
        self.rw = vtk.vtkRenderWindow()
        self.rw.SetOffScreenRendering(1)
        self.rw.SetMultiSamples(0)
        self.rw.AddRenderer(self.ren)
        self.rw.SetSize(size, size)
        self.rw.Render()  # create the context now, outside every timing
        self.backend = self.rw.GetClassName()
        caps = self.rw.ReportCapabilities() or ""
        self.gl_renderer = next((l.split(":", 1)[1].strip() for l in caps.splitlines()
                                 if "renderer string" in l.lower()), "?")
        self.gl_version = next((l.split(":", 1)[1].strip() for l in caps.splitlines()
                                if "opengl version string" in l.lower()), "?")
        self.volume = None

    def make_image(self, arr, dims, spacing):
        img = vtk.vtkImageData()
        img.SetDimensions(*dims)
        img.SetSpacing(*spacing)
        img.SetOrigin(0, 0, 0)
        va = ns.numpy_to_vtk(arr.reshape(-1), deep=False)
        va.SetName("scalars")
        img.GetPointData().SetScalars(va)
        img._keep = arr  # numpy_to_vtk(deep=False) does not own the buffer
        return img

    def make_mapper(self, img):
        m = vtk.vtkFixedPointVolumeRayCastMapper()
        m.SetInputData(img)
        m.SetBlendModeToComposite()
        m.AutoAdjustSampleDistancesOff()
        m.LockSampleDistanceToInputSpacingOff()
        m.SetSampleDistance(1.0)
        m.SetInteractiveSampleDistance(1.0)
        m.SetImageSampleDistance(1.0)
        m.SetMinimumImageSampleDistance(1.0)
        m.SetMaximumImageSampleDistance(1.0)
        m.IntermixIntersectingGeometryOff()
        m.SetNumberOfThreads(self.threads)
        return m

    def set_volume(self, img, lo, hi):
        prop = vtk.vtkVolumeProperty()
        prop.SetInterpolationTypeToLinear()
        prop.ShadeOff()
        prop.SetScalarOpacityUnitDistance(1.0)
        otf = vtk.vtkPiecewiseFunction()
        otf.AddPoint(lo, 0.0)
        otf.AddPoint(hi, 1.0)
        ctf = vtk.vtkColorTransferFunction()
        ctf.AddRGBPoint(lo, 0.0, 0.0, 0.0)
        ctf.AddRGBPoint(hi, 1.0, 1.0, 1.0)
        prop.SetColor(ctf)
        prop.SetScalarOpacity(otf)
        if self.volume is not None:
            self.ren.RemoveVolume(self.volume)
        self.volume = vtk.vtkVolume()
        self.volume.SetMapper(self.make_mapper(img))
        self.volume.SetProperty(prop)
        self.ren.AddVolume(self.volume)

    def replace_input(self, img):
        """A fresh mapper on new data (what a cold start has to build again)."""
        self.volume.SetMapper(self.make_mapper(img))

    def set_camera(self, dims, spacing, view, up=(0.0, 1.0, 0.0)):
        # docs/rendering.md: box [0,(n-1)s], centre c, R = half its diagonal; ortho with
        # parallel scale R (the image height spans 2R); d from the camera into the volume.
        ext = np.array([(n - 1) * s for n, s in zip(dims, spacing)], dtype=float)
        c = ext / 2
        R = float(np.linalg.norm(ext) / 2) or min(spacing) / 2
        d = np.array(view, dtype=float)
        d /= np.linalg.norm(d)
        u = np.array(up, dtype=float)
        u /= np.linalg.norm(u)
        if abs(d @ u) > 0.999:
            u = np.array([0.0, 0.0, 1.0])
            if abs(d @ u) > 0.999:
                u = np.array([0.0, 1.0, 0.0])
        cam = self.ren.GetActiveCamera()
        cam.ParallelProjectionOn()
        cam.SetFocalPoint(*c)
        # The fixed-point mapper places its samples at whole steps from the near clipping
        # plane (it clips each ray to the box, then snaps the start to the next step counted
        # from the ray's point on the near plane). brickcast's samples are whole steps from the
        # plane through c - R·d. So: camera at c - 2R·d, near plane at distance R, i.e. through
        # c - R·d (tangent to the bounding sphere, clipping nothing), and both tools sample the
        # same planes. (For an orthographic camera the position along d changes nothing else.)
        cam.SetPosition(*(c - 2 * R * d))
        cam.SetViewUp(*u)
        cam.OrthogonalizeViewUp()
        cam.SetParallelScale(R)
        cam.SetClippingRange(R, 3.5 * R)
        return c, R

    def render(self):
        t, c = time.perf_counter(), time.process_time()
        self.rw.Render()
        self.last_cpu = time.process_time() - c
        return time.perf_counter() - t

    def grab(self):
        """The frame as an (H, W) uint8 grey image, row 0 at the top."""
        w2i = vtk.vtkWindowToImageFilter()
        w2i.SetInput(self.rw)
        w2i.SetInputBufferTypeToRGB()
        w2i.ReadFrontBufferOff()
        w2i.Update()
        o = w2i.GetOutput()
        w, h, _ = o.GetDimensions()
        a = ns.vtk_to_numpy(o.GetPointData().GetScalars()).reshape(h, w, -1)
        return np.ascontiguousarray(a[::-1, :, 0])  # VTK's row 0 is the bottom row


def read_png_grey(path):
    r = vtk.vtkPNGReader()
    r.SetFileName(path)
    r.Update()
    o = r.GetOutput()
    w, h, _ = o.GetDimensions()
    a = ns.vtk_to_numpy(o.GetPointData().GetScalars()).reshape(h, w, -1)
    return np.ascontiguousarray(a[::-1, :, 0])


def write_png_grey(path, a):
    a = np.ascontiguousarray(a[::-1], dtype=np.uint8)
    h, w = a.shape
    img = vtk.vtkImageData()
    img.SetDimensions(w, h, 1)
    img.GetPointData().SetScalars(ns.numpy_to_vtk(a.reshape(-1), deep=True))
    wr = vtk.vtkPNGWriter()
    wr.SetFileName(path)
    wr.SetInputData(img)
    wr.Write()


def compare(bc_img, vtk_img):
    d = np.abs(bc_img.astype(np.int32) - vtk_img.astype(np.int32))
    res = {"mean_abs": float(d.mean()), "max_abs": int(d.max()),
           "frac_gt2": float((d > 2).mean()), "frac_gt6": float((d > 6).mean()),
           "mean_grey_brickcast": float(bc_img.mean()), "mean_grey_vtk": float(vtk_img.mean())}
    # Alignment check: would an integer shift of the VTK image (or a mirror) fit better?
    best = (res["mean_abs"], 0, 0, "none")
    for flip in ("none", "lr", "ud"):
        v = vtk_img if flip == "none" else (vtk_img[:, ::-1] if flip == "lr" else vtk_img[::-1])
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                s = np.roll(np.roll(v, dy, axis=0), dx, axis=1)
                m = float(np.abs(bc_img.astype(np.int32)[2:-2, 2:-2]
                                 - s.astype(np.int32)[2:-2, 2:-2]).mean())
                if m < best[0] - 1e-9:
                    best = (m, dx, dy, flip)
    res["best_alignment"] = {"mean_abs_interior": best[0], "dx": best[1], "dy": best[2],
                             "mirror": best[3]}
    return res, d


# --------------------------------------------------------------------------------------------


def prepare_volumes(args, bc):
    os.makedirs(args.work, exist_ok=True)
    vols = []
    with open(os.path.join(args.data, "volumes.json")) as f:
        meta = {os.path.basename(v["file"]): v for v in json.load(f)}
    for name, fname in (("embryo", "embryo_256x256x256_uint8.raw"),
                        ("cthead", "cthead_256x256x113_uint16.raw")):
        if args.volumes and name not in args.volumes:
            continue
        m = meta[fname]
        src = os.path.join(args.data, m["file"])
        # Copy the raw file next to the stores so both tools read from the same device.
        raw = os.path.join(args.work, fname)
        if not os.path.exists(raw) or os.path.getsize(raw) != os.path.getsize(src):
            shutil.copyfile(src, raw)
        store = os.path.join(args.work, name + ".bcs")
        if not os.path.exists(store):
            dims = ",".join(str(x) for x in m["dims"])
            sp = ",".join(repr(float(x)) for x in m["spacing"])
            subprocess.run([bc, "convert", raw, "--dims", dims, "--dtype",
                            RAW_DTYPES[m["dtype"]], "--spacing", sp, "--byte-order",
                            m["byteorder"], "-o", store], check=True, capture_output=True)
        vols.append((name, raw, store))
    if args.phantom:
        n = args.phantom
        name = f"phantom{n}"
        if not args.volumes or name in args.volumes:
            store = os.path.join(args.work, name + ".bcs")
            raw = os.path.join(args.work, f"{name}_{n}x{n}x{n}_uint8.raw")
            if not os.path.exists(store):
                log(f"generating {store} ...")
                subprocess.run([bc, "generate", "-o", store, "--dims", f"{n},{n},{n}"],
                               check=True, capture_output=True)
            if not os.path.exists(raw) or os.path.getmtime(raw) < os.path.getmtime(store):
                log(f"reassembling {raw} from the store's bricks ...")
                store_to_raw(store, raw)
            vols.append((name, raw, store))
    return vols


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--brickcast", default=os.path.join(REPO, "target", "release", "brickcast"))
    ap.add_argument("--data", default=os.path.join(REPO, "..", "shared", "data"))
    ap.add_argument("--work", default=os.path.join(HERE, "work"),
                    help="scratch stores and raw copies (default bench/peers/work)")
    ap.add_argument("--out", default=os.path.join(HERE, "out"))
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    ap.add_argument("--runs", type=int, default=5,
                    help="timed memory-resident renders, VTK and brickcast interleaved")
    ap.add_argument("--cold-runs", type=int, default=5,
                    help="cold end-to-end runs (0: memory-resident only)")
    ap.add_argument("--kernel", default="auto",
                    help="brickcast --kernel (default auto: what the CPU gets; the kernel "
                         "used is in results.json)")
    ap.add_argument("--full-range", default=None,
                    help="volumes that also get the full-range case, comma-separated (default "
                         "all; 'none': only the --window cases)")
    ap.add_argument("--phantom", type=int, default=512,
                    help="also a generated N^3 u8 phantom (0: none)")
    ap.add_argument("--volumes", type=lambda s: s.split(","), default=None,
                    help="subset, e.g. embryo,cthead,phantom512")
    ap.add_argument("--views", default="0,0,1;1,1,1")
    ap.add_argument("--window", action="append", default=None, metavar="VOLUME=LO,HI",
                    help="also render VOLUME with the linear ramp over [LO, HI] (a window "
                         "transfer function: transparent below LO, opaque from HI; brickcast "
                         "--tf-range LO,HI); repeatable (default: cthead=600,3000; 'none' for "
                         "no window)")
    ap.add_argument("--save-images", action="store_true",
                    help="save side-by-side PNGs for every case (default: only when the "
                         "mean abs difference exceeds 1 grey level)")
    args = ap.parse_args()

    bc = os.path.abspath(args.brickcast)
    if not os.path.exists(bc):
        sys.exit(f"{bc} not found: cargo build --release -p brickcast")
    os.makedirs(args.out, exist_ok=True)
    tmp = os.path.join(args.work, "tmp")
    os.makedirs(tmp, exist_ok=True)
    T = args.threads
    views = [v.strip() for v in args.views.split(";") if v.strip()]

    mach = machine_info()
    vr = VtkRenderer(T)
    vtk_version = vtk.vtkVersion.GetVTKVersionFull()
    bc_version = subprocess.run([bc, "--version"], capture_output=True, text=True).stdout.strip()
    log(f"machine: {mach['cpu']}, {mach['cores']} cores, {mach['memory_gib']} GiB, "
        f"Linux {mach['kernel']}; load average at start "
        f"{' '.join(f'{x:.2f}' for x in mach['loadavg_at_start'])} (the machine is shared: "
        f"other work running during the timings widens the min–max ranges)")
    log(f"VTK {vtk_version} (vtkFixedPointVolumeRayCastMapper), window {vr.backend}, "
        f"GL: {vr.gl_renderer} / {vr.gl_version}")
    log(f"{bc_version}; threads {T} on both sides; 512x512; runs {args.runs} (+1 warm-up), "
        f"cold runs {args.cold_runs}")
    log("cold reads: fsync + posix_fadvise(POSIX_FADV_DONTNEED) on the file (VTK: the raw "
        "file, by this script; brickcast: the store, by --cold), residency checked with "
        "mincore")

    vols = prepare_volumes(args, bc)
    results = {"machine": mach, "vtk_version": vtk_version, "vtk_window": vr.backend,
               "gl_renderer": vr.gl_renderer, "gl_version": vr.gl_version,
               "brickcast_version": bc_version, "threads": T, "size": [512, 512],
               "runs": args.runs, "cold_runs": args.cold_runs, "kernel_asked": args.kernel,
               "command": sys.argv,
               "cold_method": "fsync + posix_fadvise(DONTNEED), checked with mincore; VTK: "
                              "raw file; brickcast: store (--cold)",
               "env": {k: os.environ.get(k) for k in
                       ("VTK_DEFAULT_OPENGL_WINDOW", "LP_NUM_THREADS", "GALLIUM_DRIVER")},
               "cases": []}

    windows = {}
    for w in (args.window if args.window is not None else ["cthead=600,3000"]):
        if w == "none":
            continue
        vname, rng = w.split("=", 1)
        wlo, whi = (float(x) for x in rng.split(","))
        windows.setdefault(vname, []).append((wlo, whi))
    full = None if args.full_range is None else set(
        v for v in args.full_range.split(",") if v and v != "none")
    runs_of = []
    for name, raw, store in vols:
        if full is None or name in full:
            runs_of.append((name, raw, store, None))
        for wr in windows.get(name, []):
            runs_of.append((name, raw, store, wr))

    for name, raw, store, window in runs_of:
        hd = read_header(store)
        dims, sp = hd["dims"], hd["spacing"]
        lo, hi = (min(0.0, hd["vmin"]), hd["vmax"]) if window is None else window
        dt = DTYPES[hd["voxel_type"]][1]
        log(f"\n== {name}: {dims[0]}x{dims[1]}x{dims[2]} {hd['dtype']}, spacing "
            f"{sp[0]:g},{sp[1]:g},{sp[2]:g}, range [{lo:g}, {hi:g}], raw {raw}, store {store}")
        arr = np.fromfile(raw, dtype=dt)
        assert arr.size == dims[0] * dims[1] * dims[2], "raw size does not match the store"
        img = vr.make_image(arr, dims, sp)
        vr.set_volume(img, lo, hi)

        for view in views:
            vdir = [float(x) for x in view.split(",")]
            wtag = "" if window is None else f"_window{lo:g}_{hi:g}"
            tag = f"{name}{wtag}_view{view.replace(',', '_').replace('-', 'm')}"
            case = {"volume": name, "dims": list(dims), "dtype": hd["dtype"],
                    "spacing": list(sp), "tf_range": [lo, hi], "window": window is not None,
                    "view": vdir}

            # ---- memory-resident, interleaved: one VTK render, one brickcast render ----
            # (on a shared machine the load changes within seconds; the ratio of each pair
            # is measured under the same load, so its median and range are the figure)
            vr.replace_input(img)
            vr.set_camera(dims, sp, vdir)
            first = vr.render()
            png = os.path.join(tmp, tag + ".png")
            sj = os.path.join(tmp, tag + ".json")
            brickcast_render(bc, store, view, T, png, sj, "conventional",
                             tf_range=(lo, hi), kernel=args.kernel)  # warm-up
            vtk_t, bc_t, pair, bc_samples, bc_kernel = [], [], [], None, None
            vtk_cpu = []
            for _ in range(args.runs):
                vtk_t.append(vr.render())
                vtk_cpu.append(vr.last_cpu)
                st, _ = brickcast_render(bc, store, view, T, png, sj, "conventional",
                                         tf_range=(lo, hi), kernel=args.kernel)
                bc_t.append(st["render_s"])
                pair.append(vtk_t[-1] / bc_t[-1])
                bc_samples, bc_kernel = st["samples"], st.get("kernel")
            vtk_img = vr.grab()
            case["vtk_first_render_s"] = first
            case["vtk_render"] = summary(vtk_t)
            case["vtk_render_cpu"] = summary(vtk_cpu)
            case["brickcast_render"] = summary(bc_t)
            case["brickcast_samples"] = bc_samples
            case["brickcast_kernel"] = bc_kernel
            case["ratio_render"] = {
                "median": case["vtk_render"]["median"] / case["brickcast_render"]["median"],
                "min_over_min": min(vtk_t) / min(bc_t),
                "pairs": summary(pair)}

            bc_img = read_png_grey(png)
            cmp_, diff = compare(bc_img, vtk_img)
            case["image"] = cmp_
            if args.save_images or cmp_["mean_abs"] > 1.0:
                amp = np.clip(diff * 8, 0, 255).astype(np.uint8)
                side = np.hstack([bc_img, vtk_img, amp])
                p = os.path.join(args.out, tag + "_brickcast_vtk_diffx8.png")
                write_png_grey(p, side)
                case["image"]["side_by_side"] = os.path.relpath(p, REPO)

            # ---- end to end from a cold file (interleaved) ----------------------------
            if args.cold_runs <= 0:
                results["cases"].append(case)
                log(f"-- view {view}")
                log(f"   memory-resident  VTK {fmt(case['vtk_render'])} (first render "
                    f"{first:.4f} s; CPU {fmt(case['vtk_render_cpu'])}) | brickcast "
                    f"{fmt(case['brickcast_render'])} ({bc_kernel}) "
                    f"| VTK/brickcast {case['ratio_render']['median']:.2f}x, per pair "
                    f"{fmt(case['ratio_render']['pairs'], 'x')}")
                log(f"   image            mean |Δ| {cmp_['mean_abs']:.3f} grey levels")
                continue
            vtk_e2e, vtk_read, vtk_rend, bc_e2e, bc_load = [], [], [], [], []
            vtk_res, bc_cold = [], None
            for _ in range(args.cold_runs):
                before, after = evict(raw)
                vtk_res.append([before[0], after[0], after[1]])
                t0 = time.perf_counter()
                a2 = np.fromfile(raw, dtype=dt)
                img2 = vr.make_image(a2, dims, sp)
                t1 = time.perf_counter()
                vr.replace_input(img2)
                vr.rw.Render()
                frame = vr.grab()
                t2 = time.perf_counter()
                vtk_e2e.append(t2 - t0)
                vtk_read.append(t1 - t0)
                vtk_rend.append(t2 - t1)
                st, bc_cold = brickcast_render(bc, store, view, T, os.path.join(tmp, tag + "_cold.png"),
                                               sj, "data", cold=True, tf_range=(lo, hi),
                                               kernel=args.kernel)
                bc_e2e.append(st["total_s"])
                bc_load.append(st["load_s"])
                del img2, a2
            case["vtk_cold_frame_equals_warm"] = bool(np.array_equal(frame, vtk_img))
            case["vtk_e2e"] = summary(vtk_e2e)
            case["vtk_e2e_read"] = summary(vtk_read)
            case["vtk_e2e_first_render_and_readback"] = summary(vtk_rend)
            case["vtk_cold_residency_pages_before_after_total"] = vtk_res
            case["brickcast_e2e"] = summary(bc_e2e)
            case["brickcast_e2e_load"] = summary(bc_load)
            case["brickcast_cold_line"] = bc_cold
            case["ratio_e2e"] = {
                "median": case["vtk_e2e"]["median"] / case["brickcast_e2e"]["median"],
                "min_over_min": min(vtk_e2e) / min(bc_e2e)}
            vr.replace_input(img)

            results["cases"].append(case)
            res_min = max(r[1] for r in vtk_res) / max(1, vtk_res[0][2])
            log(f"-- view {view}")
            log(f"   memory-resident  VTK {fmt(case['vtk_render'])} (first render {first:.4f} s)"
                f" | brickcast {fmt(case['brickcast_render'])} ({bc_kernel}) | VTK/brickcast "
                f"{case['ratio_render']['median']:.2f}x, per pair "
                f"{fmt(case['ratio_render']['pairs'], 'x')}")
            log(f"   cold end-to-end  VTK {fmt(case['vtk_e2e'])} (read {fmt(case['vtk_e2e_read'])})"
                f" | brickcast {fmt(case['brickcast_e2e'])} | VTK/brickcast "
                f"{case['ratio_e2e']['median']:.2f}x")
            log(f"   cold check       VTK raw: {vtk_res[0][0]}/{vtk_res[0][2]} pages resident "
                f"before, at most {100 * res_min:.1f}% after eviction; brickcast: {bc_cold}")
            ba = cmp_["best_alignment"]
            log(f"   image            mean |Δ| {cmp_['mean_abs']:.3f} grey levels, max "
                f"{cmp_['max_abs']}, >2: {100 * cmp_['frac_gt2']:.2f}%, >6: "
                f"{100 * cmp_['frac_gt6']:.2f}% (mean grey bc {cmp_['mean_grey_brickcast']:.2f},"
                f" vtk {cmp_['mean_grey_vtk']:.2f}); best shift dx={ba['dx']} dy={ba['dy']} "
                f"mirror={ba['mirror']} -> {ba['mean_abs_interior']:.3f}")
        del img, arr
        vr.ren.RemoveVolume(vr.volume)
        vr.volume = None

    results["machine"]["loadavg_at_end"] = list(os.getloadavg())
    log(f"\nload average at end {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    path = os.path.join(args.out, "results.json")
    with open(path, "w") as f:
        json.dump(results, f, indent=1)
    log(f"\nwrote {os.path.relpath(path, REPO)}")

    log("\nsummary (medians; ratio = VTK time / brickcast time; pairs: median [min–max] of "
        "the interleaved pairs' ratios)")
    log(f"{'case':<26}{'VTK mem':>9}{'bc mem':>9}{'ratio':>7}{'pairs':>20}{'VTK e2e':>9}"
        f"{'bc e2e':>9}{'ratio':>7}{'|Δ|':>7}")
    for c in results["cases"]:
        win = f" [{c['tf_range'][0]:g},{c['tf_range'][1]:g}]" if c.get("window") else ""
        lab = f"{c['volume']}{win} {','.join(f'{x:g}' for x in c['view'])}"
        p = c["ratio_render"]["pairs"]
        pairs = f"{p['median']:.2f} [{p['min']:.2f}–{p['max']:.2f}]"
        e2e = (f"{c['vtk_e2e']['median']:>9.4f}{c['brickcast_e2e']['median']:>9.4f}"
               f"{c['ratio_e2e']['median']:>7.2f}") if "vtk_e2e" in c else f"{'–':>9}{'–':>9}{'–':>7}"
        log(f"{lab:<26}{c['vtk_render']['median']:>9.4f}{c['brickcast_render']['median']:>9.4f}"
            f"{c['ratio_render']['median']:>7.2f}{pairs:>20}{e2e}{c['image']['mean_abs']:>7.3f}")


if __name__ == "__main__":
    main()
