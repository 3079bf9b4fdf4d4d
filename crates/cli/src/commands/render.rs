//! `render`: one frame, its outputs and its stats.

use super::*;

/// Checks, before any work, that the stats can be written to `path`: its directory exists and
/// it is not a directory. Unlike the images (written to a temporary file and renamed), the
/// stats are written straight into `path`, so a special file there is written through, not
/// replaced: `--stats-json /dev/stdout` (or a FIFO) works.
pub(super) fn check_stats_output(path: &Path) -> Result<()> {
    match std::fs::metadata(path) {
        Ok(m) if m.is_dir() => bail!(
            "{}: cannot write the stats: it is a directory",
            path.display()
        ),
        Ok(_) => Ok(()),
        Err(_) => Ok(check_output(path, "stats")?),
    }
}

/// Writes the optional outputs, then the image; if any fails, removes those already written,
/// so a failed render leaves nothing behind (a stats file that was not a regular file, such
/// as /dev/stdout, is never removed).
pub(super) fn write_outputs(
    image: &Image,
    png: &Path,
    npy: Option<&PathBuf>,
    stats_json: Option<(&PathBuf, String)>,
) -> Result<()> {
    let mut written: Vec<PathBuf> = Vec::new();
    let result = (|| -> Result<()> {
        if let Some(p) = npy {
            image.write_npy(p)?;
            written.push(p.clone());
        }
        if let Some((p, json)) = &stats_json {
            let regular = std::fs::metadata(p).map_or(true, |m| m.is_file());
            std::fs::write(p, json.as_bytes())
                .map_err(|e| anyhow!("{}: cannot write stats: {e}", p.display()))?;
            if regular {
                written.push(p.to_path_buf());
            }
        }
        image.write_png(png)?;
        Ok(())
    })();
    if result.is_err() {
        for p in written {
            let _ = std::fs::remove_file(p);
        }
    }
    result
}

pub(super) fn render_cmd(a: RenderArgs) -> Result<()> {
    if a.print_request {
        let spec = frame_spec(&a.view, Some(&a.exec));
        spec.build()
            .map_err(|err| anyhow!(err.spelled(Param::flag)))?;
        outln!("{}", serde_json::to_string_pretty(&spec)?);
        return Ok(());
    }
    let output = a.output.clone().context("-o/--output is required")?;
    check_output(&output, "image")?;
    if let Some(p) = &a.out_npy {
        check_output(p, ".npy image")?;
    }
    if let Some(p) = &a.stats_json {
        check_stats_output(p)?;
    }
    let mut frame = frame_request(&a.view, &a.exec)?;
    let cancel = &ctrl_c().1;
    let started = Instant::now();
    let renderer = open_renderer(&a.input, &a.raw, &a.exec, &a.io, &frame)?;
    resolve_range(&a.view, &a.exec, &mut frame, &renderer, &a.input, &a.raw)?;
    let result = if a.progressive {
        if let Some(d) = &a.passes_dir {
            std::fs::create_dir_all(d)
                .with_context(|| format!("--passes-dir {}: cannot create", d.display()))?;
        }
        let mut failed = None;
        let r = renderer.render_progressive(&frame, cancel, |level, image, _| {
            if let (Some(d), None) = (&a.passes_dir, &failed) {
                if let Err(e) = image.write_png(&d.join(format!("pass-{level}.png"))) {
                    failed = Some(e);
                }
            }
        });
        if let Some(e) = failed {
            return Err(e.into());
        }
        r
    } else {
        renderer.render_from(&frame, cancel, started)
    };
    let (image, mut stats) = match result {
        Err(ExecError::Interrupted) => return Err(Interrupted.into()),
        r => r?,
    };
    if a.physical_bound {
        note!(
            "measuring the physical bound: 3 renders from memory, one sequential read, 3 warm frames"
        );
        stats.physical = match renderer.physical_bound(&frame, stats.bytes_read, cancel) {
            Err(ExecError::Interrupted) => return Err(Interrupted.into()),
            r => Some(r?),
        };
    }
    if cancel.is_cancelled() {
        return Err(Interrupted.into());
    }
    let json = match &a.stats_json {
        Some(p) => Some((p, stats_with_range(&stats, &frame, &renderer)? + "\n")),
        None => None,
    };
    write_outputs(&image, &output, a.out_npy.as_ref(), json)?;
    if a.stats {
        out!("{}", stats.table());
    }
    Ok(())
}

/// `--stats-json`'s object: the stats, and `tf_range`, the range the frame rendered with.
pub(super) fn stats_with_range<S: brickcast_store::Storage>(
    stats: &brickcast_exec::RenderStats,
    frame: &FrameRequest,
    renderer: &Renderer<S>,
) -> Result<String> {
    let mut v = serde_json::to_value(stats)?;
    let used = brickcast_request::range_used(frame, renderer.store().header());
    v.as_object_mut()
        .expect("stats serialise to an object")
        .insert("tf_range".into(), used.to_vec().into());
    Ok(serde_json::to_string_pretty(&v)?)
}

/// The command-line options that render `camera`'s view alone with `brickcast render`
/// (`{:?}` prints the shortest digits that parse back to the same f64); the angles only
/// when the orbit's request has them.
pub(super) fn view_options(camera: &Camera, angles: bool) -> String {
    let v = |x: [f64; 3]| format!("{:?},{:?},{:?}", x[0], x[1], x[2]);
    let mut line = format!("--view {} --up {}", v(camera.view), v(camera.up));
    if angles {
        line += &format!(
            " --azimuth {:?} --elevation {:?}",
            camera.azimuth, camera.elevation
        );
    }
    line
}

/// One frame's stats as `render --stats-json` writes them, plus the frame's number, view,
/// up and angles.
pub(super) fn frame_stats(
    index: u32,
    camera: &Camera,
    stats: &brickcast_exec::RenderStats,
) -> Result<serde_json::Value> {
    let mut v = serde_json::to_value(stats)?;
    let map = v.as_object_mut().expect("stats serialise to an object");
    map.insert("frame".into(), index.into());
    map.insert("view".into(), camera.view.to_vec().into());
    map.insert("up".into(), camera.up.to_vec().into());
    map.insert("azimuth".into(), camera.azimuth.into());
    map.insert("elevation".into(), camera.elevation.into());
    Ok(v)
}
