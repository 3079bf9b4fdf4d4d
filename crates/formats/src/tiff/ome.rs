//! The part of a TIFF's ImageDescription that brickcast reads: an OME-TIFF's OME-XML, or an
//! ImageJ hyperstack's `key=value` lines — the plane counts and order of the one image, and
//! its physical pixel sizes.

/// What the OME-XML says about the file's image.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Ome {
    /// The plane size (OME-XML only; ImageJ does not repeat it).
    pub size_x: Option<u64>,
    pub size_y: Option<u64>,
    pub size_z: u64,
    pub size_c: u64,
    pub size_t: u64,
    /// The order of Z, C and T, fastest first (from `DimensionOrder`, e.g. `XYZCT` → `ZCT`).
    pub order: [u8; 3],
    /// `PhysicalSizeX/Y/Z` where given; in their own unit when the three share one, else in µm.
    pub spacing: [Option<f64>; 3],
}

/// Metres per unit of an OME length unit.
fn unit_metres(u: &str) -> Option<f64> {
    Some(match u {
        "m" => 1.0,
        "cm" => 1e-2,
        "mm" => 1e-3,
        "µm" | "μm" | "um" | "micron" => 1e-6,
        "nm" => 1e-9,
        "pm" => 1e-12,
        "Å" | "A" => 1e-10,
        _ => return None,
    })
}

/// Parses `desc` when it is OME-XML; `Ok(None)` when it is not (any other description).
pub(super) fn parse(desc: &str) -> Result<Option<Ome>, String> {
    let t = desc.trim_start();
    if !(t.starts_with("<?xml") || t.starts_with("<OME") || t.starts_with("<ome:OME"))
        || !t.contains("OME")
    {
        return Ok(None);
    }
    let doc = roxmltree::Document::parse(t)
        .map_err(|e| format!("the ImageDescription's OME-XML does not parse: {e}"))?;
    let root = doc.root_element();
    if root.tag_name().name() != "OME" {
        return Ok(None);
    }
    let images: Vec<_> = root
        .children()
        .filter(|n| n.is_element() && n.tag_name().name() == "Image")
        .collect();
    let image = match images.as_slice() {
        [] => return Err("OME-XML describes no Image".into()),
        [one] => *one,
        many => {
            return Err(format!(
                "OME-XML describes {} images; brickcast reads OME-TIFF files holding one",
                many.len()
            ))
        }
    };
    let pixels = image
        .children()
        .find(|n| n.is_element() && n.tag_name().name() == "Pixels")
        .ok_or("OME-XML Image has no Pixels element")?;
    let size = |name: &str| -> Result<u64, String> {
        match pixels.attribute(name) {
            None => Err(format!("OME-XML Pixels has no {name}")),
            Some(v) => v
                .trim()
                .parse::<u64>()
                .ok()
                .filter(|&n| n >= 1)
                .ok_or_else(|| format!("OME-XML Pixels {name}=\"{v}\" is not a positive integer")),
        }
    };
    let order_attr = pixels.attribute("DimensionOrder").unwrap_or("XYZCT");
    let ob = order_attr.as_bytes();
    let order = match ob {
        [b'X', b'Y', a, b, c] => [*a, *b, *c],
        _ => {
            return Err(format!(
                "OME-XML DimensionOrder \"{order_attr}\" is not XY followed by Z, C and T"
            ))
        }
    };
    let mut sorted = order;
    sorted.sort_unstable();
    if sorted != *b"CTZ" {
        return Err(format!(
            "OME-XML DimensionOrder \"{order_attr}\" is not XY followed by Z, C and T"
        ));
    }
    let mut phys = [None; 3];
    let mut units = [None; 3];
    for (i, axis) in ["X", "Y", "Z"].iter().enumerate() {
        if let Some(v) = pixels.attribute(format!("PhysicalSize{axis}").as_str()) {
            let x: f64 = v
                .trim()
                .parse()
                .ok()
                .filter(|x: &f64| x.is_finite() && *x > 0.0)
                .ok_or_else(|| {
                    format!("OME-XML PhysicalSize{axis}=\"{v}\" is not a positive number")
                })?;
            phys[i] = Some(x);
            let u = pixels
                .attribute(format!("PhysicalSize{axis}Unit").as_str())
                .unwrap_or("µm");
            units[i] = Some(u);
        }
    }
    // Mixed units (say µm in x and y, mm in z) are brought to µm.
    let given: Vec<&str> = units.iter().flatten().copied().collect();
    if given.windows(2).any(|w| w[0] != w[1]) {
        for (p, u) in phys.iter_mut().zip(units) {
            if let (Some(x), Some(u)) = (*p, u) {
                let m = unit_metres(u).ok_or_else(|| {
                    format!("OME-XML unit \"{u}\" is not a length unit brickcast knows")
                })?;
                *p = Some(x * m / 1e-6);
            }
        }
    }
    Ok(Some(Ome {
        size_x: Some(size("SizeX")?),
        size_y: Some(size("SizeY")?),
        size_z: size("SizeZ")?,
        size_c: size("SizeC")?,
        size_t: size("SizeT")?,
        order,
        spacing: phys,
    }))
}

/// Parses `desc` when it is an ImageJ description (`ImageJ=…` then `key=value` lines); `xres`
/// and `yres` are the page's XResolution and YResolution (pixels per unit). ImageJ orders the
/// planes of a hyperstack channel fastest, then slice, then frame.
pub(super) fn imagej(
    desc: &str,
    xres: Option<f64>,
    yres: Option<f64>,
) -> Result<Option<Ome>, String> {
    if !desc.starts_with("ImageJ=") {
        return Ok(None);
    }
    let get = |key: &str| {
        desc.lines()
            .find_map(|l| l.strip_prefix(key).and_then(|r| r.strip_prefix('=')))
            .map(str::trim)
    };
    let count = |key: &str| -> Result<Option<u64>, String> {
        match get(key) {
            None => Ok(None),
            Some(v) => v
                .parse::<u64>()
                .ok()
                .filter(|&n| n >= 1)
                .map(Some)
                .ok_or_else(|| format!("ImageJ description {key}={v} is not a positive integer")),
        }
    };
    let c = count("channels")?.unwrap_or(1);
    let t = count("frames")?.unwrap_or(1);
    let z = match (count("slices")?, count("images")?) {
        (Some(z), _) => z,
        (None, Some(n)) if n % (c * t) == 0 => n / (c * t),
        (None, Some(n)) => {
            return Err(format!(
                "ImageJ description: images={n} is not a multiple of channels × frames = {}",
                c * t
            ))
        }
        (None, None) => 1,
    };
    let per_pixel = |r: Option<f64>| r.filter(|r| r.is_finite() && *r > 0.0).map(|r| 1.0 / r);
    let dz = match get("spacing") {
        None => None,
        Some(v) => Some(
            v.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite() && *x > 0.0)
                .ok_or_else(|| {
                    format!("ImageJ description spacing={v} is not a positive number")
                })?,
        ),
    };
    Ok(Some(Ome {
        size_x: None,
        size_y: None,
        size_z: z,
        size_c: c,
        size_t: t,
        order: *b"CZT",
        spacing: [per_pixel(xres), per_pixel(yres), dz],
    }))
}

impl Ome {
    /// The indices, among the file's `pages` full-resolution pages, of the z-planes of
    /// `channel` and `time`, in z order.
    pub(super) fn planes(
        &self,
        channel: u64,
        time: u64,
        pages: usize,
    ) -> Result<Vec<usize>, String> {
        let (z, c, t) = (self.size_z, self.size_c, self.size_t);
        let total = z.saturating_mul(c).saturating_mul(t);
        if total != pages as u64 {
            return Err(format!(
                "OME-XML describes {z} z × {c} channels × {t} time points = {total} planes, but \
                 the file holds {pages} pages (planes in other files are not read)"
            ));
        }
        if channel >= c {
            return Err(format!("--channel {channel}: the image has {c} channel(s)"));
        }
        if time >= t {
            return Err(format!("--time {time}: the image has {t} time point(s)"));
        }
        let size = |a: u8| match a {
            b'Z' => z,
            b'C' => c,
            _ => t,
        };
        // Stride of each axis: the product of the sizes of the faster axes.
        let stride = |a: u8| {
            let pos = self.order.iter().position(|&o| o == a).unwrap_or(0);
            self.order[..pos].iter().map(|&o| size(o)).product::<u64>()
        };
        let base = channel * stride(b'C') + time * stride(b'T');
        let sz = stride(b'Z');
        Ok((0..z).map(|k| (base + k * sz) as usize).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn xml(pixels: &str) -> String {
        format!(
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?><OME xmlns=\"http://www.openmicroscopy.org/Schemas/OME/2016-06\"><Image ID=\"Image:0\"><Pixels ID=\"Pixels:0\" {pixels}><Channel ID=\"Channel:0:0\"/></Pixels></Image></OME>"
        )
    }

    #[test]
    fn not_ome_is_none() {
        assert_eq!(parse("ImageJ=1.53\nimages=3\n"), Ok(None));
        assert_eq!(parse(""), Ok(None));
    }

    #[test]
    fn reads_sizes_spacing_and_planes() {
        let o = parse(&xml(
            "DimensionOrder=\"XYCZT\" Type=\"uint16\" SizeX=\"4\" SizeY=\"3\" SizeZ=\"5\" SizeC=\"2\" SizeT=\"1\" PhysicalSizeX=\"0.5\" PhysicalSizeY=\"0.25\" PhysicalSizeZ=\"2\"",
        ))
        .unwrap()
        .unwrap();
        assert_eq!(
            (o.size_x, o.size_y, o.size_z, o.size_c),
            (Some(4), Some(3), 5, 2)
        );
        assert_eq!(o.spacing, [Some(0.5), Some(0.25), Some(2.0)]);
        // C is fastest: channel 1's planes are the odd pages.
        assert_eq!(o.planes(1, 0, 10).unwrap(), vec![1, 3, 5, 7, 9]);
        assert_eq!(o.planes(0, 0, 10).unwrap(), vec![0, 2, 4, 6, 8]);
        assert!(o.planes(2, 0, 10).unwrap_err().contains("--channel 2"));
        assert!(o.planes(0, 0, 9).unwrap_err().contains("9 pages"));
    }

    #[test]
    fn mixed_units_become_micrometres() {
        let o = parse(&xml(
            "DimensionOrder=\"XYZCT\" SizeX=\"1\" SizeY=\"1\" SizeZ=\"1\" SizeC=\"1\" SizeT=\"1\" PhysicalSizeX=\"500\" PhysicalSizeXUnit=\"nm\" PhysicalSizeY=\"0.5\" PhysicalSizeZ=\"0.002\" PhysicalSizeZUnit=\"mm\"",
        ))
        .unwrap()
        .unwrap();
        let s: Vec<f64> = o.spacing.iter().map(|v| v.unwrap()).collect();
        assert!(
            (s[0] - 0.5).abs() < 1e-12 && (s[1] - 0.5).abs() < 1e-12 && (s[2] - 2.0).abs() < 1e-12,
            "{s:?}"
        );
    }

    #[test]
    fn imagej_hyperstacks() {
        let d = "ImageJ=1.53t\nimages=12\nchannels=2\nslices=3\nframes=2\nhyperstack=true\nunit=micron\nspacing=2.5\n";
        let o = imagej(d, Some(4.0), Some(2.0)).unwrap().unwrap();
        assert_eq!((o.size_z, o.size_c, o.size_t), (3, 2, 2));
        assert_eq!(o.spacing, [Some(0.25), Some(0.5), Some(2.5)]);
        // Channel fastest, then slice, then frame.
        assert_eq!(o.planes(1, 1, 12).unwrap(), vec![7, 9, 11]);
        let o = imagej("ImageJ=1.5\nimages=7\n", None, None)
            .unwrap()
            .unwrap();
        assert_eq!((o.size_z, o.spacing), (7, [None; 3]));
        assert_eq!(imagej("made by hand", None, None), Ok(None));
        assert!(imagej("ImageJ=1\nimages=7\nchannels=2\n", None, None)
            .unwrap_err()
            .contains("multiple"));
        assert!(imagej("ImageJ=1\nspacing=-1\n", None, None)
            .unwrap_err()
            .contains("spacing=-1"));
    }

    #[test]
    fn malformed_ome_is_an_error() {
        assert!(parse("<?xml version=\"1.0\"?><OME><Image>")
            .unwrap_err()
            .contains("does not parse"));
        assert!(parse(&xml(
            "SizeX=\"0\" SizeY=\"1\" SizeZ=\"1\" SizeC=\"1\" SizeT=\"1\""
        ))
        .unwrap_err()
        .contains("SizeX"));
        assert!(parse(&xml(
            "DimensionOrder=\"XYZZT\" SizeX=\"1\" SizeY=\"1\" SizeZ=\"1\" SizeC=\"1\" SizeT=\"1\""
        ))
        .unwrap_err()
        .contains("DimensionOrder"));
    }
}
