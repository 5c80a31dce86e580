//! `rlvo synth`: render synthetic sequences to disk (EuRoC / TUM layouts),
//! whole evaluation suites, or one preview PNG per world family.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};

use crate::error::Error;
use crate::synth::{export, suites, FrameBuffer, SynthSequence, SynthSpec, WorldFamily};

/// Output layout on disk.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// EuRoC ASL (`mav0/cam0/...`, ground truth CSV).
    Euroc,
    /// TUM RGB-D (`rgb/`, `rgb.txt`, `groundtruth.txt`).
    Tum,
}

/// Arguments of `rlvo synth`.
#[derive(Args, Debug)]
pub struct SynthArgs {
    /// World family: office, hall, street, clutter.
    #[arg(long, default_value = "office")]
    pub world: String,
    /// Motion: `random` (procedural spline).
    #[arg(long, default_value = "random")]
    pub motion: String,
    /// Number of frames.
    #[arg(long, default_value_t = 300)]
    pub frames: usize,
    /// Seed of world, motion and noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output layout.
    #[arg(long, value_enum, default_value_t = Format::Euroc)]
    pub format: Format,
    /// Random (training-style) photometrics instead of the mild default.
    #[arg(long)]
    pub hard: bool,
    /// Render a named evaluation suite (euroc-motion, tum-motion,
    /// kitti-motion) into one subdirectory per sequence.
    #[arg(long)]
    pub suite: Option<String>,
    /// Root of the shared data (for suites).
    #[arg(long, default_value = "../shared/data")]
    pub data: PathBuf,
    /// Write one sample PNG per world family instead.
    #[arg(long)]
    pub preview: bool,
    /// Time rendering instead: this many frames per family at 640x480 on
    /// this thread (wall and on-CPU time, which excludes time waiting for a
    /// core on a loaded machine).
    #[arg(long)]
    pub bench: Option<usize>,
    /// Output directory.
    #[arg(long, default_value = "synth-out")]
    pub out: PathBuf,
}

fn bar(len: usize, msg: String) -> ProgressBar {
    let pb = ProgressBar::new(len as u64);
    pb.set_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} {elapsed}<{eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb.set_message(msg);
    pb
}

fn write(
    seq: &SynthSequence,
    format: Format,
    dir: &std::path::Path,
    name: &str,
) -> Result<(), Error> {
    let pb = bar(seq.len(), name.to_string());
    match format {
        Format::Euroc => export::write_euroc(seq, dir, || pb.inc(1))?,
        Format::Tum => export::write_tum(seq, dir, || pb.inc(1))?,
    };
    pb.finish();
    Ok(())
}

/// On-CPU time of this thread (Linux `schedstat`), seconds.
fn thread_cpu_seconds() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = text.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

fn bench(frames: usize, seed: u64) -> Result<(), Error> {
    let mut frame = FrameBuffer::default();
    // full size, and the RL training resolution (half size)
    for scale in [1.0, 0.5] {
        let camera = crate::synth::tartanair_camera().scaled(scale);
        for world in WorldFamily::ALL {
            let spec = SynthSpec::new(world, seed)
                .with_frames(frames.max(1))
                .with_camera(camera);
            let seq = SynthSequence::new(spec)?;
            // bake the textures first
            seq.render(0, &mut frame)?;
            let wall = std::time::Instant::now();
            let cpu = thread_cpu_seconds();
            for i in 0..seq.len() {
                seq.render(i, &mut frame)?;
            }
            let n = seq.len() as f64;
            let wall_ms = wall.elapsed().as_secs_f64() * 1e3 / n;
            let cpu_ms = match (cpu, thread_cpu_seconds()) {
                (Some(a), Some(b)) => format!("{:.2}", (b - a) * 1e3 / n),
                _ => "n/a".to_string(),
            };
            println!(
                "{world:8} {} quads: {wall_ms:.2} ms/frame wall, {cpu_ms} ms/frame on CPU ({}x{}, {} frames)",
                seq.scene().quads.len(),
                camera.width,
                camera.height,
                seq.len()
            );
        }
    }
    Ok(())
}

/// Run `rlvo synth`.
pub fn run(args: SynthArgs) -> Result<(), Error> {
    if let Some(frames) = args.bench {
        return bench(frames, args.seed);
    }
    if args.preview {
        std::fs::create_dir_all(&args.out).map_err(|e| Error::io(&args.out, e))?;
        let mut frame = FrameBuffer::default();
        for world in WorldFamily::ALL {
            let seq = SynthSequence::new(
                SynthSpec::new(world, args.seed).with_frames(args.frames.clamp(1, 60)),
            )?;
            let i = seq.len() / 2;
            seq.render(i, &mut frame)?;
            let (w, h) = frame.size();
            let path = args.out.join(format!("{world}.png"));
            export::write_png(&path, frame.image(), w, h)?;
            println!(
                "{} ({} quads, frame {i})",
                path.display(),
                seq.scene().quads.len()
            );
        }
        return Ok(());
    }
    if let Some(name) = &args.suite {
        let suite = suites::Suite::from_name(name)?;
        let specs = suite.specs(&args.data)?;
        for (name, spec) in specs {
            let seq = SynthSequence::new(spec)?;
            write(&seq, args.format, &args.out.join(&name), &name)?;
        }
        return Ok(());
    }
    if args.motion != "random" {
        return Err(Error::InvalidArgument(format!(
            "unknown {} `{}`",
            "motion", args.motion
        )));
    }
    let world: WorldFamily = args.world.parse()?;
    let spec = if args.hard {
        SynthSpec::training(world, args.seed, args.frames)?
    } else {
        SynthSpec::new(world, args.seed).with_frames(args.frames)
    };
    let seq = SynthSequence::new(spec)?;
    write(
        &seq,
        args.format,
        &args.out,
        &format!("{world} seed {}", args.seed),
    )
}
