//! Several channels end to end: `convert` of several single-channel files and of every
//! channel of an OME-Zarr image into one store, `render --channel-tf`, and their one-line
//! errors.

mod common;

use std::path::{Path, PathBuf};

use common::*;

fn nrrd(c: &Case, name: &str, dims: [usize; 3], shift: usize) -> (PathBuf, Volume) {
    // Channel `shift`: the blob moved along x, so that the channels differ.
    let mut v = Volume::blob(dims, [1.0, 1.0, 1.5]);
    let n = v.voxels.bytes.len();
    v.voxels.bytes.rotate_left((shift * 2 * 3) % n);
    let p = write(&c.input, name, v.nrrd(Encoding::Raw, Endian::Little));
    (p, v)
}

fn render(input: &Path, out: &Path, extra: &[&str]) -> Png {
    let mut a = strings(&["render", &s(input), "-o", &s(out), "--size", "48x40"]);
    a.extend(strings(extra));
    run_ok(&a);
    read_png(out)
}

#[test]
fn files_and_ome_zarr_channels_convert_and_render() {
    let c = Case::new();
    let dims = [20, 18, 14];
    let (a, va) = nrrd(&c, "a.nrrd", dims, 0);
    let (b, vb) = nrrd(&c, "b.nrrd", dims, 5);
    let two = c.out("two.bcs");
    let out = run_ok(&["convert", &s(&a), &s(&b), "-o", &s(&two), "--brick", "8"]);
    assert!(out.stdout.contains("2 channels"), "{out}");
    let bytes = std::fs::read(&two).unwrap();
    assert_eq!(u32_at(&bytes, 8), 3, "version 3");
    assert_eq!(u32_at(&bytes, 160), 2, "two channels");
    let info = run_ok(&["info", &s(&two)]);
    assert!(info.stdout.contains("channels       2"), "{info}");
    assert!(info.stdout.contains("  channel 1"), "{info}");
    let json = info_json(&two);
    assert_eq!(json["channels"], 2, "{json}");

    let both = render(
        &two,
        &c.out("both.png"),
        &[
            "--channel-tf",
            "0:green:100,3000",
            "--channel-tf",
            "1:magenta:100,3000",
        ],
    );
    assert_eq!(both.color, png::ColorType::Rgba);
    assert!(both.pixels.chunks(4).any(|p| p[0] > 0 && p[1] > 0));
    // Channel 1 off: the one-channel store of a.nrrd with the same channel.
    let off = render(
        &two,
        &c.out("off.png"),
        &["--channel-tf", "0:green:100,3000", "--channel-tf", "1:off"],
    );
    let one = c.out("one.bcs");
    run_ok(&["convert", &s(&a), "-o", &s(&one), "--brick", "8"]);
    assert_eq!(
        u32_at(&std::fs::read(&one).unwrap(), 8),
        2,
        "one channel: version 2"
    );
    let single = render(
        &one,
        &c.out("single.png"),
        &["--channel-tf", "0:green:100,3000"],
    );
    assert_eq!(off.pixels, single.pixels);
    // A JSON file of channels is the same as the flags.
    let json = write(
        &c.input,
        "ch.json",
        r#"[{"channel": 0, "color": "green", "range": [100, 3000]},
            {"channel": 1, "color": "magenta", "range": [100, 3000]}]"#,
    );
    let from_file = render(&two, &c.out("file.png"), &["--channel-tf", &s(&json)]);
    assert_eq!(from_file.pixels, both.pixels);

    // Every channel of an OME-Zarr image: the same store as the two files.
    let zarr = ome_zarr_channels(&c.input, &[&va, &vb]);
    let z = c.out("zarr.bcs");
    run_ok(&[
        "convert",
        &s(&zarr),
        "--channels",
        "all",
        "-o",
        &s(&z),
        "--brick",
        "8",
    ]);
    let zb = render(
        &z,
        &c.out("z.png"),
        &[
            "--channel-tf",
            "0:green:100,3000",
            "--channel-tf",
            "1:magenta:100,3000",
        ],
    );
    assert_eq!(zb.pixels, both.pixels);
    // The same image read in place with --channels all: the same image again, with no copy.
    let tfs = [
        "--channel-tf",
        "0:green:100,3000",
        "--channel-tf",
        "1:magenta:100,3000",
    ];
    let mut args = vec!["--channels", "all"];
    args.extend(tfs);
    let in_place = render(&zarr, &c.out("in-place.png"), &args);
    assert_eq!(in_place.color, png::ColorType::Rgba);
    assert_eq!(in_place.pixels, both.pixels);
    let mut args = vec!["--channels", "0,1", "--compositing", "mip"];
    args.extend(tfs);
    let mip_in_place = render(&zarr, &c.out("in-place-mip.png"), &args);
    let mut args = vec!["--compositing", "mip"];
    args.extend(tfs);
    assert_eq!(
        mip_in_place.pixels,
        render(&z, &c.out("z-mip.png"), &args).pixels
    );
    // --channels on a store or a volume file is refused in one line.
    let out = run(&strings(&[
        "render",
        &s(&two),
        "-o",
        &s(&c.out("x.png")),
        "--channels",
        "all",
    ]));
    assert!(
        !out.status.success() && out.stderr.contains("read in place"),
        "{out}"
    );
    // --channels 1 alone: a one-channel store of channel 1.
    let z1 = c.out("z1.bcs");
    run_ok(&[
        "convert",
        &s(&zarr),
        "--channels",
        "1",
        "-o",
        &s(&z1),
        "--brick",
        "8",
    ]);
    assert_eq!(u32_at(&std::fs::read(&z1).unwrap(), 8), 2);
    let zarr_b = render(
        &z1,
        &c.out("z1.png"),
        &["--channel-tf", "0:magenta:100,3000"],
    );
    let only_b = render(
        &two,
        &c.out("only-b.png"),
        &[
            "--channel-tf",
            "0:off",
            "--channel-tf",
            "1:magenta:100,3000",
        ],
    );
    assert_eq!(zarr_b.pixels, only_b.pixels);

    // MIP of both channels: each channel's maximum in its colour, added (RGBA).
    let mip = render(
        &two,
        &c.out("mip.png"),
        &[
            "--compositing",
            "mip",
            "--channel-tf",
            "0:green:100,3000",
            "--channel-tf",
            "1:magenta:100,3000",
        ],
    );
    assert_eq!(mip.color, png::ColorType::Rgba);
    assert!(mip.pixels.chunks(4).any(|p| p[0] > 0 && p[1] > 0));
    assert_ne!(mip.pixels, both.pixels);
    // An orbit of several channels: RGBA frames, as its renders are.
    let gif = c.out("turn.gif");
    let out = run_ok(&[
        "orbit",
        &s(&two),
        "-o",
        &s(&gif),
        "--frames",
        "2",
        "--size",
        "24x20",
    ]);
    assert!(out.stdout.contains("2 frames"), "{out}");
    assert!(std::fs::metadata(&gif).unwrap().len() > 100);
}

#[test]
fn channel_mistakes_are_one_line_errors() {
    let c = Case::new();
    let dims = [12, 10, 9];
    let (a, _) = nrrd(&c, "a.nrrd", dims, 0);
    let (b, _) = nrrd(&c, "b.nrrd", dims, 3);
    let (small, _) = nrrd(&c, "small.nrrd", [12, 10, 8], 0);
    let two = c.out("two.bcs");
    run_ok(&["convert", &s(&a), &s(&b), "-o", &s(&two)]);
    let cases: Vec<(Vec<String>, Vec<&str>)> = vec![
        (
            strings(&[
                "render",
                &s(&two),
                "-o",
                &s(&c.out("x.png")),
                "--channel-tf",
                "5:green",
            ]),
            vec!["channel 5 does not exist"],
        ),
        (
            strings(&[
                "render",
                &s(&two),
                "-o",
                &s(&c.out("x.png")),
                "--channel-tf",
                "0:mauve",
            ]),
            vec!["neither a colour"],
        ),
        (
            strings(&[
                "render",
                &s(&two),
                "-o",
                &s(&c.out("x.png")),
                "--channel-tf",
                "0:green:9",
            ]),
            vec!["LO,HI"],
        ),
        (
            strings(&[
                "render",
                &s(&two),
                "-o",
                &s(&c.out("x.png")),
                "--compositing",
                "average",
            ]),
            vec!["emission-absorption, mip or minip"],
        ),
        (
            strings(&["convert", &s(&a), &s(&small), "-o", &s(&c.out("x.bcs"))]),
            vec!["channel 1 is 12x10x8"],
        ),
        (
            strings(&[
                "convert",
                &s(&a),
                "--channels",
                "0,0",
                "-o",
                &s(&c.out("x.bcs")),
            ]),
            vec!["twice"],
        ),
        (
            strings(&[
                "convert",
                &s(&a),
                &s(&b),
                "--channels",
                "2",
                "-o",
                &s(&c.out("x.bcs")),
            ]),
            vec!["there are 2 inputs"],
        ),
        (
            strings(&[
                "convert",
                &s(&a),
                "--channels",
                "1",
                "-o",
                &s(&c.out("x.bcs")),
            ]),
            vec!["channel axis"],
        ),
        (
            strings(&["export", &s(&two), "-o", &s(&c.out("x.zarr"))]),
            vec!["2 channels", "one channel only"],
        ),
    ];
    for (args, want) in cases {
        let out = run(&args);
        check_failure(&out, &want).unwrap_or_else(|e| panic!("{args:?}: {e}"));
    }
}

/// An ImageJ hyperstack of `vols` as channels: pages channel fastest, then slice.
fn imagej_hyperstack(path: &Path, vols: &[&Volume]) {
    use tiff::encoder::{colortype, TiffEncoder};
    use tiff::tags::Tag;
    let [w, h, nz] = vols[0].dims;
    let n = w * h;
    let desc = format!(
        "ImageJ=1.53t\nimages={}\nchannels={}\nslices={nz}\nhyperstack=true\n",
        nz * vols.len(),
        vols.len()
    );
    let mut e = TiffEncoder::new(std::fs::File::create(path).unwrap()).unwrap();
    for z in 0..nz {
        for v in vols {
            let page: Vec<u16> = (0..n).map(|i| v.voxels.value(z * n + i) as u16).collect();
            let mut img = e
                .new_image::<colortype::Gray16>(w as u32, h as u32)
                .unwrap();
            img.encoder()
                .write_tag(Tag::ImageDescription, desc.as_str())
                .unwrap();
            img.write_data(&page).unwrap();
        }
    }
}

#[test]
fn every_channel_of_an_imagej_hyperstack_converts() {
    let c = Case::new();
    let dims = [16, 12, 10];
    let (a, va) = nrrd(&c, "a.nrrd", dims, 0);
    let (b, vb) = nrrd(&c, "b.nrrd", dims, 4);
    let tif = c.input.join("cells.tif");
    imagej_hyperstack(&tif, &[&va, &vb]);
    let from_tif = c.out("tif.bcs");
    let from_files = c.out("files.bcs");
    let spacing = ["--spacing", "1,1,1.5"];
    let mut args = strings(&[
        "convert",
        &s(&tif),
        "--channels",
        "all",
        "-o",
        &s(&from_tif),
    ]);
    args.extend(strings(&spacing));
    run_ok(&args);
    run_ok(&["convert", &s(&a), &s(&b), "-o", &s(&from_files)]);
    let t = std::fs::read(&from_tif).unwrap();
    assert_eq!(u32_at(&t, 160), 2, "two channels");
    let tf = [
        "--channel-tf",
        "0:green:100,3000",
        "--channel-tf",
        "1:magenta:100,3000",
    ];
    let x = render(&from_tif, &c.out("t.png"), &tf);
    let y = render(&from_files, &c.out("f.png"), &tf);
    assert_eq!(x.pixels, y.pixels);
}
