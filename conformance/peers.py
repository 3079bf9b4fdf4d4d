"""Each format's peer reading: what the peer library says a file's voxels, shape and spacing
are, in brickcast's terms, plus a short description of the file's features for the table.

Every reader returns a `Reading`: `data` indexed [x][y][z] (the peer's values, scaling and
modality LUT applied, as the peer's documented reading gives them), `spacing` (x, y, z; `None`
for an axis the file does not define, which is then not compared) and `feature`. Where a
volume has more than three axes (time, channels), brickcast's default — index 0 of each —
is what the store must hold. A reader fills the `Reading` it is given, the feature first (so that the table can describe a
file the peer then fails to read); one that raises means the peer cannot read the file.
"""

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class Reading:
    feature: str = ""
    data: np.ndarray = None
    spacing: tuple = (None, None, None)
    notes: list = field(default_factory=list)


def first_of_extra_axes(a, keep):
    """a[..., 0, 0] for every axis beyond the first `keep`."""
    while a.ndim > keep:
        a = a[..., 0]
    return a


def as_xyz(a):
    """Pads a 1-D or 2-D [x][y] array to [x][y][z]."""
    while a.ndim < 3:
        a = a[..., np.newaxis]
    return a


def dtype_name(dt):
    dt = np.dtype(dt)
    s = dt.name
    if dt.byteorder == ">" or (dt.byteorder == "=" and not np.little_endian):
        s += " big-endian"
    return s


# ---------------------------------------------------------------------------------- NIfTI


def nifti(path, r):
    import nibabel as nib

    img = nib.load(str(path))
    # A CIFTI-2 file's NIfTI-2 header is its nifti_header (its header is the CIFTI XML).
    hdr = getattr(img, "nifti_header", img.header)
    shape = tuple(int(n) for n in img.shape)
    kind = {
        "Nifti1Image": "NIfTI-1",
        "Nifti1Pair": "NIfTI-1 pair",
        "Nifti2Image": "NIfTI-2",
        "Nifti2Pair": "NIfTI-2 pair",
        "AnalyzeImage": "Analyze 7.5",
        "Spm99AnalyzeImage": "Analyze (SPM99)",
        "Spm2AnalyzeImage": "Analyze (SPM2)",
    }.get(type(img).__name__, type(img).__name__)
    feats = [kind, dtype_name(hdr.get_data_dtype()), "×".join(map(str, shape))]
    # nibabel moves the scaling into the array proxy (the loaded header then says NaN).
    slope, inter = getattr(img.dataobj, "slope", None), getattr(img.dataobj, "inter", None)
    if (slope is not None and slope != 1) or (inter is not None and inter != 0):
        feats.append(f"scaled ({slope:g}, {inter:g})")
    if len(shape) > 3 and any(n > 1 for n in shape[3:]):
        feats.append("4-D" if len(shape) == 4 else f"{len(shape)}-D")
    aff = (img.affine if getattr(img, "affine", None) is not None else hdr.get_best_affine())[:3, :3]
    if np.count_nonzero(aff - np.diag(np.diag(aff))) > 0:
        feats.append("rotated")
    r.feature = ", ".join(feats)
    data = np.asanyarray(img.dataobj)
    data = as_xyz(first_of_extra_axes(data, 3))
    zooms = [float(z) for z in hdr.get_zooms()[:3]]
    zooms = [abs(z) if z != 0 else None for z in zooms]
    while len(zooms) < 3:
        zooms.append(None)
    # A 2-D image's unused third zoom is whatever the writer left there.
    if len(shape) < 3:
        zooms[2] = None
    r.data, r.spacing = data, tuple(zooms)
    return r


# ----------------------------------------------------------------------------------- NRRD


def nrrd(path, r):
    import nrrd as pynrrd

    header = pynrrd.read_header(str(path))
    t = str(header.get("type"))
    sizes = [int(s) for s in header.get("sizes", [])]
    feats = [
        f"type {t}",
        f"encoding {header.get('encoding')}",
        "×".join(map(str, sizes)),
    ]
    if header.get("endian") == "big":
        feats.append("big-endian")
    if "data file" in header or "datafile" in header:
        feats.append("detached")
    dirs = header.get("space directions")
    spacing = [None] * 3
    if dirs is not None:
        norms = []
        for d in dirs:
            d = np.asarray(d, dtype=float)
            if d.ndim == 0 or np.all(np.isnan(d)):
                continue
            norms.append(float(np.linalg.norm(d)))
            if np.count_nonzero(d) > 1:
                if "rotated" not in feats:
                    feats.append("rotated")
        spacing = (norms + [None] * 3)[:3]
    elif "spacings" in header:
        sp = [float(s) for s in header["spacings"]]
        spacing = ([s if np.isfinite(s) else None for s in sp] + [None] * 3)[:3]
    else:
        spacing = [1.0, 1.0, 1.0][: len(sizes)] + [None] * (3 - min(3, len(sizes)))
    kinds = header.get("kinds")
    if kinds and any(k not in ("domain", "space", "time") for k in kinds):
        feats.append("kinds " + " ".join(kinds))
    r.feature = ", ".join(feats)
    data, _ = pynrrd.read(str(path), index_order="F")
    if len(sizes) < 3:
        spacing = list(spacing[:2]) + [None]
    r.data = as_xyz(first_of_extra_axes(np.asarray(data), 3))
    r.spacing = tuple(spacing)
    return r


# ------------------------------------------------------------------------------ MetaImage


def metaimage(path, r):
    import SimpleITK as sitk

    text = Path(path).read_bytes()[:4096].decode("latin-1", "replace")
    fields = {}
    for line in text.splitlines():
        m = re.match(r"\s*(\w+)\s*=\s*(.*?)\s*$", line)
        if m:
            fields[m.group(1)] = m.group(2)
        if line.strip().startswith("ElementDataFile"):
            break
    feats = [fields.get("ElementType", "?"), fields.get("DimSize", "?").replace(" ", "×")]
    if fields.get("CompressedData", "False").lower() == "true":
        feats.append("compressed")
    if fields.get("ElementDataFile", "LOCAL") != "LOCAL":
        feats.append("detached")
    if int(fields.get("ElementNumberOfChannels", "1")) > 1:
        feats.append(f"{fields['ElementNumberOfChannels']} channels")
    tm = fields.get("TransformMatrix") or fields.get("Orientation") or fields.get("Rotation")
    if tm:
        m = np.array([float(v) for v in tm.split()])
        n = int(round(np.sqrt(m.size)))
        if n * n == m.size and np.count_nonzero(m.reshape(n, n) - np.diag(np.diag(m.reshape(n, n)))):
            feats.append("rotated")
    if fields.get("BinaryDataByteOrderMSB", fields.get("ElementByteOrderMSB", "False")).lower() == "true":
        feats.append("big-endian")
    r.feature = ", ".join(feats)
    img = sitk.ReadImage(str(path))
    a = sitk.GetArrayFromImage(img)  # [z][y][x] (+ components last)
    dim = img.GetDimension()
    if img.GetNumberOfComponentsPerPixel() > 1:
        a = a[..., 0]
    a = np.transpose(a, tuple(range(a.ndim))[::-1])  # [x][y][z]
    sp = list(img.GetSpacing()) + [None] * 3
    r.data = as_xyz(first_of_extra_axes(a, 3))
    r.spacing = tuple(sp[:3]) if dim >= 3 else (sp[0], sp[1], None)
    return r


# ----------------------------------------------------------------------------------- TIFF


def _ome_sizes(xml):
    sp = []
    for ax in "XYZ":
        m = re.search(rf'PhysicalSize{ax}="([^"]+)"', xml)
        sp.append(float(m.group(1)) if m else None)
    return sp


def tiff(path, r):
    import tifffile

    with tifffile.TiffFile(str(path)) as tif:
        p0 = tif.pages[0]
        feats = [
            dtype_name(p0.dtype) if p0.dtype is not None else "?",
            p0.compression.name.lower(),
        ]
        if p0.predictor and int(p0.predictor) != 1:
            feats.append(f"predictor {p0.predictor.name.lower()}")
        if p0.is_tiled:
            feats.append("tiled")
        if tif.is_bigtiff:
            feats.append("BigTIFF")
        if p0.samplesperpixel > 1:
            feats.append(f"{p0.samplesperpixel} samples ({p0.photometric.name.lower()})")
        elif p0.photometric.name not in ("MINISBLACK", "MINISWHITE"):
            feats.append(p0.photometric.name.lower())
        kind = "OME-TIFF" if tif.is_ome else "ImageJ" if tif.is_imagej else None
        if kind:
            feats.append(kind)
        pages = [p for p in tif.pages if not (int(getattr(p, "subfiletype", 0)) & 0b101)]
        feats.append(f"{len(pages)} pages")
        r.feature = ", ".join(feats)
        if kind:
            s = tif.series[0]
            a, axes = s.asarray(), s.axes
            # brickcast's defaults: channel 0, time 0; the planes are Z, Y, X.
            for i in reversed(range(len(axes))):
                if axes[i] not in "ZYX":
                    a = np.take(a, 0, axis=i)
            kept = [c for c in axes if c in "ZYX"]
            if "Z" not in kept:
                a, kept = a[np.newaxis], ["Z"] + kept
            a = np.transpose(a, [kept.index(c) for c in "ZYX"])
            if tif.is_ome:
                spacing = _ome_sizes(tif.ome_metadata)
            else:
                md = tif.imagej_metadata or {}
                res = []
                for tag in ("XResolution", "YResolution"):
                    t = p0.tags.get(tag)
                    v = t.value if t else None
                    res.append(v[1] / v[0] if v and v[0] else None)
                z = md.get("spacing")
                spacing = res + [float(z) if z is not None else None]
            spacing = [s if s is not None else 1.0 for s in spacing]
        else:
            a = np.stack([p.asarray() for p in pages])
            spacing = [1.0, 1.0, 1.0]
        if a.ndim == 4 and p0.samplesperpixel > 1:
            a = a[..., 0]
        r.data = np.transpose(a, (2, 1, 0))
        if r.data.shape[2] == 1:
            spacing[2] = None
        r.spacing = tuple(spacing)
        return r


# ----------------------------------------------------------------------------------- Zarr


def zarr_reading(path, r):
    import zarr

    node = zarr.open(str(path), mode="r")
    fmt = node.metadata.zarr_format
    feats = [f"Zarr v{fmt}"]
    attrs = dict(node.attrs)
    ms = attrs.get("multiscales") or attrs.get("ome", {}).get("multiscales")
    spacing = [1.0, 1.0, 1.0]
    if ms:
        feats.append("OME-NGFF " + str(attrs.get("ome", {}).get("version") or ms[0].get("version", "")))
        ds = ms[0]["datasets"][0]
        arr = node[ds["path"]]
        axes = [a["name"] if isinstance(a, dict) else a for a in ms[0].get("axes", ["z", "y", "x"])]
        scale = [1.0] * len(axes)
        for t in ds.get("coordinateTransformations", []):
            if t.get("type") == "scale":
                scale = t["scale"]
    else:
        arr = node
        axes = ["z", "y", "x"][-arr.ndim :] if arr.ndim <= 3 else [f"d{i}" for i in range(arr.ndim)]
        scale = [1.0] * arr.ndim
    feats.append(dtype_name(arr.dtype))
    comp = getattr(arr, "compressors", None) or ()
    feats.append("+".join(type(c).__name__.lower() for c in comp) or "uncompressed")
    feats.append("×".join(map(str, arr.shape)))
    r.feature = ", ".join(feats)
    a = np.asarray(arr[...])
    for i in reversed(range(len(axes))):
        if axes[i] not in ("z", "y", "x"):
            a = np.take(a, 0, axis=i)
    kept = [c for c in axes if c in ("z", "y", "x")]
    sc = {c: float(s) for c, s in zip(axes, scale)}
    while len(kept) < 3:
        missing = [c for c in ("z", "y", "x") if c not in kept][0]
        a = a[np.newaxis]
        kept.insert(0, missing)
        sc[missing] = None
    a = np.transpose(a, [kept.index(c) for c in ("z", "y", "x")])
    r.data = np.transpose(a, (2, 1, 0))
    spacing = [sc["x"], sc["y"], sc["z"]]
    if r.data.shape[2] == 1:
        spacing[2] = None
    r.spacing = tuple(spacing)
    return r


# ---------------------------------------------------------------------------------- DICOM


def _modality(arr, ds):
    from pydicom.pixels import apply_modality_lut

    return np.asarray(apply_modality_lut(arr, ds), dtype=np.float64)


def _dicom_feature(ds):
    ts = ds.file_meta.get("TransferSyntaxUID") if hasattr(ds, "file_meta") else None
    feats = [ts.name if ts is not None else "no transfer syntax"]
    feats.append(str(ds.get("Modality", "?")))
    if "PixelData" not in ds and "FloatPixelData" not in ds and "DoubleFloatPixelData" not in ds:
        feats.append("no pixel data")
        return feats
    feats.append(f"{ds.get('BitsAllocated', '?')}/{ds.get('BitsStored', '?')}-bit")
    if ds.get("PixelRepresentation", 0) == 1:
        feats.append("signed")
    frames = int(ds.get("NumberOfFrames", 1) or 1)
    if frames > 1:
        feats.append(f"{frames} frames")
    spp = int(ds.get("SamplesPerPixel", 1))
    pi = str(ds.get("PhotometricInterpretation", ""))
    if spp > 1 or not pi.startswith("MONOCHROME"):
        feats.append(pi or f"{spp} samples")
    slope, inter = ds.get("RescaleSlope", 1), ds.get("RescaleIntercept", 0)
    if float(slope) != 1 or float(inter) != 0:
        feats.append(f"rescale ({float(slope):g}, {float(inter):g})")
    if "ModalityLUTSequence" in ds:
        feats.append("modality LUT")
    if "ImagePositionPatient" not in ds and frames == 1:
        feats.append("no position")
    return feats


def _per_frame(ds, n):
    """Per-frame (position, orientation, slope, intercept, pixel spacing) of a multi-frame image
    from its functional groups, where it has them."""
    shared = ds.get("SharedFunctionalGroupsSequence", [None])[0]
    per = ds.get("PerFrameFunctionalGroupsSequence", [])
    out = []
    for i in range(n):
        fg = per[i] if i < len(per) else None

        def get(seq, attr):
            for g in (fg, shared):
                if g is not None and seq in g and len(g[seq].value) and attr in g[seq][0]:
                    return g[seq][0][attr].value
            return None

        out.append(
            (
                get("PlanePositionSequence", "ImagePositionPatient"),
                get("PlaneOrientationSequence", "ImageOrientationPatient"),
                get("PixelValueTransformationSequence", "RescaleSlope"),
                get("PixelValueTransformationSequence", "RescaleIntercept"),
                get("PixelMeasuresSequence", "PixelSpacing"),
            )
        )
    return out


def _stack(slices, positions, orientation):
    """Sorted along the slice normal, with the mean gap as z spacing (brickcast's rule)."""
    if orientation is None or any(p is None for p in positions):
        return np.stack(slices), None
    o = np.asarray(orientation, dtype=float)
    normal = np.cross(o[:3], o[3:])
    d = [float(np.dot(normal, np.asarray(p, dtype=float))) for p in positions]
    order = sorted(range(len(d)), key=lambda i: d[i])
    dz = (d[order[-1]] - d[order[0]]) / (len(d) - 1) if len(d) > 1 else None
    return np.stack([slices[i] for i in order]), dz


def dicom(path, r):
    """One DICOM file, alone (the suite converts it alone in a directory)."""
    import pydicom

    ds = pydicom.dcmread(str(path))
    r.feature = ", ".join(_dicom_feature(ds))
    arr = ds.pixel_array
    frames = int(ds.get("NumberOfFrames", 1) or 1)
    spp = int(ds.get("SamplesPerPixel", 1))
    ps = ds.get("PixelSpacing")
    if frames > 1:
        info = _per_frame(ds, frames)
        slices = []
        for i in range(frames):
            f = arr[i]
            if spp > 1:
                f = f[..., 0]
            slope, inter = info[i][2], info[i][3]
            if slope is not None or inter is not None:
                f = f * float(slope if slope is not None else 1) + float(inter if inter is not None else 0)
                slices.append(np.asarray(f, dtype=np.float64))
            else:
                slices.append(_modality(f, ds))
        positions = [x[0] for x in info]
        orientation = info[0][1] or ds.get("ImageOrientationPatient")
        offsets = ds.get("GridFrameOffsetVector")
        if all(p is None for p in positions) and offsets is not None and orientation is not None and "ImagePositionPatient" in ds:
            # RT dose: frames at GridFrameOffsetVector along the normal from ImagePositionPatient.
            o = np.asarray(orientation, dtype=float)
            normal = np.cross(o[:3], o[3:])
            ipp = np.asarray(ds.ImagePositionPatient, dtype=float)
            positions = [ipp + float(v) * normal for v in offsets]
        a, dz = _stack(slices, positions, orientation)
        if info[0][4] is not None:
            ps = info[0][4]
    else:
        if spp > 1:
            arr = arr[..., 0]
        a = _modality(arr, ds)[np.newaxis]
        # brickcast's documented rule for one image: SpacingBetweenSlices, else SliceThickness,
        # else 1; pixel spacing 1 without PixelSpacing.
        dz = next((float(ds.get(t)) for t in ("SpacingBetweenSlices", "SliceThickness") if ds.get(t) not in (None, "")), 1.0)
        if ps is None:
            ps = (1.0, 1.0)
            r.notes.append("no PixelSpacing: 1 expected")
    if ps is not None and not all(float(v) > 0 for v in ps):
        r.notes.append(f"PixelSpacing {list(ps)} is not a spacing: x, y not compared")
        ps = None
    r.data = np.transpose(a, (2, 1, 0))
    if ps is None:
        r.notes.append("no PixelSpacing: spacing not compared")
        r.spacing = (None, None, dz)
    else:
        r.spacing = (float(ps[1]), float(ps[0]), dz)
    return r


def dicom_series(files, r):
    import pydicom

    dss = [pydicom.dcmread(str(f)) for f in files]
    feats = _dicom_feature(dss[0])
    feats.insert(0, f"series of {len(files)}")
    r.feature = ", ".join(feats)
    slices = [_modality(ds.pixel_array, ds) for ds in dss]
    a, dz = _stack(
        slices, [ds.get("ImagePositionPatient") for ds in dss], dss[0].get("ImageOrientationPatient")
    )
    r.data = np.transpose(a, (2, 1, 0))
    ps = dss[0].get("PixelSpacing")
    r.spacing = (float(ps[1]), float(ps[0]), dz) if ps is not None else (None, None, dz)
    return r


READERS = {
    "NIfTI": nifti,
    "NRRD": nrrd,
    "MetaImage": metaimage,
    "TIFF": tiff,
    "Zarr": zarr_reading,
    "DICOM": dicom,
}
