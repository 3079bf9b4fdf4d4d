//! `mpirun -n N brickcast orbit …`: the orbit's frames rendered one after another by every
//! rank, each rank through its one long-lived renderer (so it keeps its region's bricks
//! cached from frame to frame), and written by rank 0 as `orbit` writes them.

use brickcast_mpi::{Driver, Job};

use super::render_mpi::{distributed_frame, finish, input_of, mmap_of, session_of};
use super::*;

pub(super) fn orbit_mpi_cmd(a: OrbitArgs) -> Result<()> {
    let root = || orbit_job(&a).map_err(|e| format!("{e:#}"));
    let done = brickcast_mpi::session(root, mmap_of, |d| orbit_frames(&a, d));
    finish(done)
}

fn axis(a: &OrbitArgs) -> OrbitAxis {
    match a.axis {
        Axis::Up => OrbitAxis::Up,
        Axis::World(k) => OrbitAxis::World(k),
    }
}

/// Rank 0's job, with the checks `orbit` makes before any work.
fn orbit_job(a: &OrbitArgs) -> Result<Job> {
    let image = input_of(&a.input, &a.raw)?;
    AnimationFormat::for_path(&a.output)?;
    if let Some(p) = &a.stats_json {
        check_stats_output(p)?;
    }
    let frame = frame_spec(&a.view, Some(&a.exec));
    let request = frame
        .build()
        .map_err(|err| anyhow!(err.spelled(Param::flag)))?;
    Orbit::new(&request, a.frames, axis(a))?;
    Ok(Job {
        input: a.input.clone(),
        frame,
        session: session_of(&a.exec, &a.io),
        brick: a.exec.brick,
        more_inputs: Vec::new(),
        image,
    })
}

/// Rank 0: every frame of the orbit on every rank, into the animation. Frame `i` is the
/// job's frame with the orbit's view and up for `i` (and no angles, as [`Orbit::frame`]).
fn orbit_frames(a: &OrbitArgs, d: &mut Driver<'_>) -> Result<()> {
    let cancel = &ctrl_c().1;
    let started = Instant::now();
    let spec = d.job().frame.clone();
    let request = spec
        .build()
        .map_err(|err| anyhow!(err.spelled(Param::flag)))?;
    let orbit = Orbit::new(&request, a.frames, axis(a))?;
    let angles = request.camera.azimuth != 0.0 || request.camera.elevation != 0.0;
    let format = AnimationFormat::for_path(&a.output)?;
    let channels = d
        .renderer(0)
        .context("the job has no input")?
        .store()
        .channels();
    let shape = FrameShape {
        width: request.camera.width,
        height: request.camera.height,
        channels: image_channels(&request, channels),
    };
    let mut writer = AnimationWriter::create(&a.output, format, shape, a.frames, a.fps)?;
    let pb = ProgressBar::new(a.frames as u64);
    pb.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} frames ({eta} left)")
            .expect("valid template")
            .progress_chars("=> "),
    );
    pb.set_message(format!("rendering on {} ranks", d.ranks()));
    let mut lines = Vec::new();
    let mut stats = Vec::new();
    for i in 0..a.frames {
        let camera = orbit.frame(i).camera;
        let mut frame = spec.clone();
        if i > 0 {
            (frame.view, frame.up) = (camera.view, camera.up);
            (frame.azimuth, frame.elevation) = (0.0, 0.0);
        }
        let finished = distributed_frame(d, 0, &frame, cancel).inspect_err(|_| pb.abandon())?;
        writer.push(&finished.image)?;
        lines.push(format!("frame {i}: {}", view_options(&camera, angles)));
        if a.stats_json.is_some() {
            let mut s = serde_json::to_value(&finished.summary)?;
            let map = s
                .as_object_mut()
                .expect("a summary serialises to an object");
            map.insert("frame".into(), i.into());
            map.insert("view".into(), camera.view.to_vec().into());
            map.insert("up".into(), camera.up.to_vec().into());
            stats.push(s);
        }
        pb.inc(1);
    }
    pb.finish_and_clear();
    finish_orbit(a.stats_json.as_ref(), &stats, writer)?;
    for line in &lines {
        outln!("{line}");
    }
    outln!(
        "wrote {} ({}, {} frames of {}x{} at {} fps, {} ranks) in {:.2} s",
        a.output.display(),
        format.name(),
        a.frames,
        shape.width,
        shape.height,
        num(a.fps),
        d.ranks(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
