"""Files written by the peers' writers from a peer's shipped voxels: the voxel types,
encodings, compressions and layouts the shipped test files leave out (nibabel, pynrrd,
SimpleITK, tifffile, zarr). Deterministic: the same files, byte for byte where the writer
allows (gzip timestamps aside), from the same source volume.

The source is a 40×48×24 crop of MRIcron's ch2.nii.gz (uint8), or — without mricron-data —
a crop of nibabel's anatomical.nii.
"""

import struct
from pathlib import Path

import numpy as np


def source_volume():
    import nibabel as nib

    ch2 = Path("/usr/share/mricron/templates/ch2.nii.gz")
    if ch2.exists():
        a = np.asarray(nib.load(str(ch2)).dataobj)[60:100, 80:128, 70:94]
    else:
        a = np.asarray(nib.load(str(Path(nib.__file__).parent / "tests/data/anatomical.nii")).dataobj)
        a = a[:40, :48, :24]
    return np.asarray(a, dtype=np.uint8)  # [x][y][z]


def variants(v):
    """Voxels of each type, exact in it, from the uint8 volume v."""
    i = v.astype(np.int64)
    return {
        "uint8": v,
        "int8": (i - 128).astype(np.int8),
        "int16": (i * 10 - 1000).astype(np.int16),
        "uint16": (i * 200).astype(np.uint16),
        "int32": (i * 1000 - 100000).astype(np.int32),
        "uint32": (i * 100000).astype(np.uint32),
        "int64": (i * 3 - 7).astype(np.int64),
        "float32": (i * 0.375).astype(np.float32),
        # Past 2^24 and odd: not exact in f32.
        "int32-wide": (i * 100003 + 16777217).astype(np.int32),
        # NaN and infinities among finite values (no data, docs/format.md § Non-finite voxels).
        "float32-nonfinite": np.where(i % 17 == 0, np.nan, np.where(i % 23 == 0, np.inf, i * 0.375)).astype(np.float32),
        # f64: values that survive f32 (halves), and values that do not (tenths).
        "float64": (i * 0.5).astype(np.float64),
        "float64-tenths": (i * 0.1).astype(np.float64),
    }


def _patch_scaling(path, slope, inter):
    """Sets scl_slope, scl_inter of an uncompressed NIfTI-1 file in place (bytes 112..120)."""
    with open(path, "r+b") as f:
        f.seek(112)
        f.write(struct.pack("<ff", slope, inter))


def nifti(out, v, ts):
    import nibabel as nib

    aff = np.diag([0.8, 0.9, 1.5, 1.0])
    made = []

    def save(img, name):
        img.to_filename(str(out / name))
        made.append(name)

    for name in ("uint8", "int8", "int16", "uint16", "int32", "uint32", "int32-wide", "int64", "float32", "float32-nonfinite", "float64", "float64-tenths"):
        img = nib.Nifti1Image(ts[name], aff, dtype=ts[name].dtype)
        save(img, f"nifti1-{name}.nii")
    save(nib.Nifti1Image(ts["int16"], aff, dtype=np.int16), "nifti1-int16.nii.gz")
    # Scaling: int16 stored, slope/intercept exact (integers), then not (0.5, -10.25).
    for name, (s, i) in {"int-scaled": (2.0, -1024.0), "frac-scaled": (0.5, -10.25)}.items():
        img = nib.Nifti1Image(ts["int16"], aff, dtype=np.int16)
        img.header.set_slope_inter(1.0, 0.0)
        save(img, f"nifti1-int16-{name}.nii")
        _patch_scaling(out / f"nifti1-int16-{name}.nii", s, i)
    be = nib.Nifti1Image(ts["int16"].astype(">i2"), aff, dtype=np.dtype(">i2"))
    save(be, "nifti1-int16-big-endian.nii")
    save(nib.Nifti2Image(ts["int16"], aff, dtype=np.int16), "nifti2-int16.nii")
    save(nib.Nifti1Pair(ts["int16"], aff, dtype=np.int16), "nifti1-pair-int16.hdr")
    save(nib.AnalyzeImage(ts["int16"], aff, dtype=np.int16), "analyze-int16.hdr")
    t4 = np.stack([ts["int16"], ts["int16"] + 1, ts["int16"] + 2], axis=-1)
    save(nib.Nifti1Image(t4, aff, dtype=np.int16), "nifti1-int16-4d.nii")
    c, s = np.cos(0.3), np.sin(0.3)
    rot = np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]]) @ aff
    save(nib.Nifti1Image(ts["int16"], rot, dtype=np.int16), "nifti1-int16-rotated.nii")
    return made


def nrrd(out, v, ts):
    import nrrd as pynrrd

    made = []
    hdr = {"spacings": [0.8, 0.9, 1.5]}
    for name in ("uint8", "int8", "int16", "uint16", "int32", "uint32", "int32-wide", "float32", "float32-nonfinite", "float64", "float64-tenths"):
        pynrrd.write(str(out / f"{name}.nrrd"), ts[name], dict(hdr, encoding="raw"))
        made.append(f"{name}.nrrd")
    for enc in ("gzip", "bzip2", "ascii"):
        pynrrd.write(str(out / f"int16-{enc}.nrrd"), ts["int16"], dict(hdr, encoding=enc))
        made.append(f"int16-{enc}.nrrd")
    pynrrd.write(str(out / "int16-big-endian.nrrd"), ts["int16"].astype(">i2"), dict(hdr, encoding="raw", endian="big"))
    made.append("int16-big-endian.nrrd")
    pynrrd.write(str(out / "int16-detached.nhdr"), ts["int16"], dict(hdr, encoding="raw"), detached_header=True)
    made.append("int16-detached.nhdr")
    sd = {"space": "left-posterior-superior", "space directions": np.diag([0.8, 0.9, 1.5]), "encoding": "raw"}
    pynrrd.write(str(out / "int16-space-directions.nrrd"), ts["int16"], sd)
    made.append("int16-space-directions.nrrd")
    return made


def metaimage(out, v, ts):
    import SimpleITK as sitk

    made = []
    for name in ("uint8", "int8", "int16", "uint16", "int32", "uint32", "int32-wide", "float32", "float32-nonfinite", "float64", "float64-tenths"):
        img = sitk.GetImageFromArray(np.ascontiguousarray(np.transpose(ts[name], (2, 1, 0))))
        img.SetSpacing((0.8, 0.9, 1.5))
        sitk.WriteImage(img, str(out / f"{name}.mha"))
        made.append(f"{name}.mha")
    img = sitk.GetImageFromArray(np.ascontiguousarray(np.transpose(ts["int16"], (2, 1, 0))))
    img.SetSpacing((0.8, 0.9, 1.5))
    sitk.WriteImage(img, str(out / "int16-compressed.mha"), useCompression=True)
    sitk.WriteImage(img, str(out / "int16-detached.mhd"))
    made += ["int16-compressed.mha", "int16-detached.mhd"]
    return made


def tiff(out, v, ts):
    import tifffile

    made = []
    zyx = {k: np.ascontiguousarray(np.transpose(a, (2, 1, 0))) for k, a in ts.items()}

    def w(name, a, **kw):
        tifffile.imwrite(str(out / name), a, photometric="minisblack", **kw)
        made.append(name)

    for name in ("uint8", "int8", "int16", "uint16", "uint32", "int32", "int32-wide", "float32", "float32-nonfinite", "float64", "float64-tenths"):
        w(f"{name}.tif", zyx[name])
    for comp in ("lzw", "zlib", "packbits", "zstd", "lzma"):
        w(f"uint16-{comp}.tif", zyx["uint16"], compression=comp)
    w("uint16-lzw-predictor.tif", zyx["uint16"], compression="lzw", predictor=True)
    w("float32-zlib-float-predictor.tif", zyx["float32"], compression="zlib", predictor=3)
    w("uint16-tiled.tif", zyx["uint16"], tile=(16, 16))
    w("uint16-bigtiff.tif", zyx["uint16"], bigtiff=True)
    tifffile.imwrite(
        str(out / "uint16-imagej.tif"),
        zyx["uint16"],
        imagej=True,
        resolution=(1 / 0.8, 1 / 0.9),
        metadata={"spacing": 1.5, "unit": "um", "axes": "ZYX"},
    )
    made.append("uint16-imagej.tif")
    tifffile.imwrite(
        str(out / "uint16-ome.ome.tif"),
        zyx["uint16"],
        ome=True,
        photometric="minisblack",
        metadata={"axes": "ZYX", "PhysicalSizeX": 0.8, "PhysicalSizeY": 0.9, "PhysicalSizeZ": 1.5},
    )
    made.append("uint16-ome.ome.tif")
    czyx = np.stack([zyx["uint16"], zyx["uint16"] // 2])
    tifffile.imwrite(str(out / "uint16-ome-2channels.ome.tif"), czyx, ome=True, photometric="minisblack", metadata={"axes": "CZYX"})
    made.append("uint16-ome-2channels.ome.tif")
    rgb = np.stack([zyx["uint8"]] * 3, axis=-1)
    tifffile.imwrite(str(out / "uint8-rgb.tif"), rgb, photometric="rgb")
    made.append("uint8-rgb.tif")
    return made


def zarr_files(out, v, ts):
    import zarr
    from zarr.codecs import BloscCodec, GzipCodec, ZstdCodec

    made = []
    zyx = {k: np.ascontiguousarray(np.transpose(a, (2, 1, 0))) for k, a in ts.items()}

    def arr(name, a, fmt, **kw):
        z = zarr.create_array(store=str(out / name), shape=a.shape, chunks=(8, 16, 16), dtype=a.dtype, zarr_format=fmt, **kw)
        z[...] = a
        made.append(name)

    for name in ("uint8", "int8", "int16", "uint16", "int32", "uint32", "int32-wide", "float32", "float32-nonfinite", "float64", "float64-tenths"):
        arr(f"v3-{name}.zarr", zyx[name], 3)
    arr("v3-uint16-uncompressed.zarr", zyx["uint16"], 3, compressors=None)
    arr("v3-uint16-gzip.zarr", zyx["uint16"], 3, compressors=GzipCodec())
    arr("v3-uint16-zstd.zarr", zyx["uint16"], 3, compressors=ZstdCodec())
    arr("v3-uint16-blosc.zarr", zyx["uint16"], 3, compressors=BloscCodec())
    import numcodecs

    arr("v2-uint16-blosc.zarr", zyx["uint16"], 2, compressors=numcodecs.Blosc())
    arr("v2-uint16-zlib.zarr", zyx["uint16"], 2, compressors=numcodecs.Zlib())
    arr("v2-uint16-zstd.zarr", zyx["uint16"], 2, compressors=numcodecs.Zstd())
    arr("v2-uint16-uncompressed.zarr", zyx["uint16"], 2, compressors=None)
    # OME-NGFF 0.4 (Zarr v2) and 0.5 (Zarr v3) images of one level with a scale.
    axes = [{"name": n, "type": "space", "unit": "micrometer"} for n in ("z", "y", "x")]
    ms = {"axes": axes, "datasets": [{"path": "0", "coordinateTransformations": [{"type": "scale", "scale": [1.5, 0.9, 0.8]}]}]}
    g = zarr.open_group(str(out / "ngff-0.4.zarr"), mode="w", zarr_format=2)
    g.attrs["multiscales"] = [dict(ms, version="0.4", name="image")]
    a = g.create_array("0", shape=zyx["uint16"].shape, chunks=(8, 16, 16), dtype="uint16")
    a[...] = zyx["uint16"]
    made.append("ngff-0.4.zarr")
    g = zarr.open_group(str(out / "ngff-0.5.zarr"), mode="w", zarr_format=3)
    g.attrs["ome"] = {"version": "0.5", "multiscales": [dict(ms, name="image")]}
    a = g.create_array("0", shape=zyx["uint16"].shape, chunks=(8, 16, 16), dtype="uint16")
    a[...] = zyx["uint16"]
    made.append("ngff-0.5.zarr")
    return made


def generate(out):
    """Writes every derived file under out/<writer>/; returns {writer: [relative names]}."""
    v = source_volume()
    ts = variants(v)
    made = {}
    for writer, fn in (("nibabel", nifti), ("pynrrd", nrrd), ("SimpleITK", metaimage), ("tifffile", tiff), ("zarr", zarr_files)):
        d = Path(out) / writer
        d.mkdir(parents=True, exist_ok=True)
        made[writer] = fn(d, v, ts)
    return made
