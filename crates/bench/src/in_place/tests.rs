//! Unit tests of `bench in-place` on tiny images.

use super::*;
use brickcast_formats::export::{export_store, ExportOptions};
use brickcast_store::{Phantom, VoxelType};

/// A tiny image in `dir`: a phantom's store exported as an OME-Zarr with its levels, in
/// chunks of 16³ (`tiny.ome.zarr`) and of 24³ (`tiny-other.ome.zarr`).
fn tiny_images(dir: &Path) -> (PathBuf, PathBuf) {
    let src = dir.join("src.bcs");
    let mut ph = Phantom::new([48, 40, 36], VoxelType::U16, 3);
    let no = AtomicBool::new(false);
    write_store_file(&src, &mut ph, WriteOptions::default(), &mut |_, _| {}, &no).unwrap();
    let s = Store::open(&src).unwrap();
    let mut out = Vec::new();
    for (name, chunk) in [("tiny.ome.zarr", 16), ("tiny-other.ome.zarr", 24)] {
        let image = dir.join(name);
        let opts = ExportOptions {
            chunk: Some(chunk),
            ..ExportOptions::default()
        };
        export_store(&s, &image, opts, &mut |_, _| {}, &no).unwrap();
        out.push(image);
    }
    (out[0].clone(), out[1].clone())
}

fn options(image: PathBuf) -> InPlaceBenchOptions {
    InPlaceBenchOptions {
        image,
        store: None,
        planes: None,
        url: None,
        size: 24,
        frames: 3,
        runs: 2,
        index_runs: 1,
        memory: None,
        view: [1.0, 0.7, 0.4],
        tf: "viridis".into(),
        tf_range: None,
        mmap: MmapChoice::never(),
        json: None,
    }
}

#[test]
fn in_place_frames_equal_the_stores_bit_for_bit() {
    let d = tempfile::tempdir().unwrap();
    let (image, planes) = tiny_images(d.path());
    let json = d.path().join("r.json");
    let opts = InPlaceBenchOptions {
        planes: Some(planes),
        json: Some(json.clone()),
        ..options(image)
    };
    let mut out = Vec::new();
    let r = run(&opts, &mut out, &AtomicBool::new(false)).unwrap();
    let text = String::from_utf8(out).unwrap();
    // The store was made beside the image and the index written beside it.
    assert_eq!(r.store, d.path().join("tiny.bcs").display().to_string());
    assert!(d.path().join("tiny.ome.zarr.bcindex").is_file(), "{text}");
    assert_eq!(r.first_frames.len(), 2);
    for f in &r.first_frames {
        assert!(f.identical && f.indexed, "{text}");
        assert_eq!(f.frame_s.runs, 2);
        assert!(f.ratio.median.is_finite() && f.ratio.min <= f.ratio.max);
        assert!(f.chunks_decoded > 0);
    }
    let t = r.turntable.as_ref().unwrap();
    assert!(t.identical, "{text}");
    assert_eq!(t.frame_s.runs, 2);
    let i = r.index.as_ref().unwrap();
    assert!(i.index_bytes > 0 && i.share > 0.0);
    assert_eq!(i.index_s.runs, 1);
    // T1, T2, T3 and T5 judged.
    let judged = text.matches(": met").count() + text.matches(": NOT met").count();
    assert_eq!(judged, 4, "{text}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["turntable"]["frames"], 3);
    // A cancelled run stops before measuring.
    let again = InPlaceBenchOptions { json: None, ..opts };
    assert!(matches!(
        run(&again, &mut Vec::new(), &AtomicBool::new(true)),
        Err(BenchError::Interrupted)
    ));
}

#[test]
fn over_http_the_first_image_and_the_bytes_fetched() {
    let d = tempfile::tempdir().unwrap();
    let (image, _) = tiny_images(d.path());
    let server = brickcast_testkit::http::RangeServer::serve_dir(d.path().into(), "127.0.0.1:0");
    let opts = InPlaceBenchOptions {
        url: Some(server.url("/tiny.ome.zarr")),
        frames: 0,
        index_runs: 0,
        // Over HTTP the image has no index (it would be in the user's cache directory),
        // so its default value range is the coarsest level's: give the range.
        tf_range: Some([0.0, 1000.0]),
        ..options(image)
    };
    let mut out = Vec::new();
    let r = run(&opts, &mut out, &AtomicBool::new(false)).unwrap();
    let text = String::from_utf8(out).unwrap();
    let h = r.http.as_ref().unwrap();
    assert!(h.identical, "{text}");
    assert_eq!(h.first_image_s.runs, 2);
    assert!(h.first_image_s.median <= h.total_s.median, "{text}");
    assert!(h.first_bytes_fetched > 0, "{text}");
    assert!(h.total_bytes_fetched >= h.first_bytes_fetched, "{text}");
    assert_eq!(h.first_level + 1, r.image_levels, "{text}");
    assert!(
        text.contains("T4 first progressive image over HTTP"),
        "{text}"
    );
    assert!(r.turntable.is_none() && r.index.is_none());
}
