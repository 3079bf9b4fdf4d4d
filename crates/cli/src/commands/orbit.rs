//! `orbit`: a turntable through one renderer.

use super::*;

/// `brickcast orbit`: the frames of an [`Orbit`] rendered through one renderer into an
/// animation (docs/rendering.md § Orbits). The animation (and the stats file) appear only
/// when every frame is written; on Ctrl-C, SIGTERM or SIGHUP nothing is left.
pub(super) fn orbit_cmd(a: OrbitArgs) -> Result<()> {
    let cancel = &ctrl_c().1;
    let format = AnimationFormat::for_path(&a.output)?;
    if let Some(p) = &a.stats_json {
        check_stats_output(p)?;
    }
    let mut frame = frame_request(&a.view, &a.exec)?;
    let axis = match a.axis {
        Axis::Up => OrbitAxis::Up,
        Axis::World(k) => OrbitAxis::World(k),
    };
    // Checked before the store is opened; built again below with the range resolved.
    Orbit::new(&frame, a.frames, axis)?;
    let angles = frame.camera.azimuth != 0.0 || frame.camera.elevation != 0.0;
    let started = Instant::now();
    let renderer = open_renderer(&a.input, &a.raw, &a.exec, &a.io, &frame)?;
    resolve_range(&a.view, &a.exec, &mut frame, &renderer, &a.input, &a.raw)?;
    let orbit = Orbit::new(&frame, a.frames, axis)?;
    // The frames' channels depend on the store's (several channels make RGBA); opening it
    // reads only its header and index, so a bad output still costs little.
    let shape = FrameShape {
        width: frame.camera.width,
        height: frame.camera.height,
        channels: image_channels(&frame, renderer.store().channels()),
    };
    let mut writer = AnimationWriter::create(&a.output, format, shape, a.frames, a.fps)?;
    let pb = ProgressBar::new(a.frames as u64);
    pb.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} frames ({eta} left)")
            .expect("valid template")
            .progress_chars("=> "),
    );
    pb.set_message("rendering");
    let mut lines = Vec::new();
    let mut stats = Vec::new();
    let result = render_orbit(&renderer, &orbit, cancel, |f| -> Result<()> {
        writer.push(&f.image)?;
        let camera = &f.request.camera;
        lines.push(format!(
            "frame {}: {}",
            f.index,
            view_options(camera, angles)
        ));
        if a.stats_json.is_some() {
            let mut s = frame_stats(f.index, camera, &f.stats)?;
            let used = brickcast_request::range_used(&frame, renderer.store().header());
            s.as_object_mut()
                .expect("stats serialise to an object")
                .insert("tf_range".into(), used.to_vec().into());
            stats.push(s);
        }
        pb.inc(1);
        Ok(())
    });
    pb.finish_and_clear();
    if cancel.is_cancelled() {
        return Err(Interrupted.into());
    }
    if let Err(e) = result {
        if matches!(e.downcast_ref::<ExecError>(), Some(ExecError::Interrupted)) {
            return Err(Interrupted.into());
        }
        return Err(e);
    }
    finish_orbit(a.stats_json.as_ref(), &stats, writer)?;
    for line in &lines {
        outln!("{line}");
    }
    outln!(
        "wrote {} ({}, {} frames of {}x{} at {} fps) in {:.2} s",
        a.output.display(),
        format.name(),
        a.frames,
        shape.width,
        shape.height,
        num(a.fps),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// Writes an orbit's stats (when asked), then finishes its animation: the stats first, so that
/// a failure there leaves no animation; a failure of the animation removes a regular stats
/// file written here.
pub(super) fn finish_orbit(
    stats_json: Option<&PathBuf>,
    stats: &[serde_json::Value],
    writer: AnimationWriter,
) -> Result<()> {
    let mut stats_file = None;
    if let Some(p) = stats_json {
        let regular = std::fs::metadata(p).map_or(true, |m| m.is_file());
        let json = serde_json::to_string_pretty(stats)? + "\n";
        std::fs::write(p, json.as_bytes())
            .map_err(|e| anyhow!("{}: cannot write stats: {e}", p.display()))?;
        stats_file = regular.then_some(p);
    }
    if let Err(e) = writer.finish() {
        if let Some(p) = stats_file {
            let _ = std::fs::remove_file(p);
        }
        return Err(e.into());
    }
    Ok(())
}
