//! `hpgr`: the command line of hpgr-cosim (README.md, "Command line").

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use hpgr_bridge::bench::{dense_bed, scaling};
use hpgr_bridge::run::{run, write_final_particles, RunOptions};
use hpgr_bridge::scene::{BuiltScene, Scene};
use hpgr_dem::WallShape;

/// HPGR simulator: DEM particle solver co-simulated with a multibody model.
#[derive(Parser, Debug)]
#[command(name = "hpgr", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Runs a pure-DEM scene (bodies follow their prescribed velocities).
    Run {
        /// The scene file (TOML).
        scene: PathBuf,
        /// Run up to this simulated time instead of `simulation.duration_s`, s.
        #[arg(long, value_name = "SECONDS")]
        until: Option<f64>,
        /// Worker threads (default: one per core).
        #[arg(long, value_name = "N")]
        threads: Option<usize>,
        /// Write every particle at the end to this CSV file.
        #[arg(long, value_name = "FILE.csv")]
        final_particles: Option<PathBuf>,
        /// Write the run summary to this JSON file.
        #[arg(long, value_name = "FILE.json")]
        summary: Option<PathBuf>,
    },
    /// Validates a scene without running it and describes it.
    Check {
        /// The scene file (TOML).
        scene: PathBuf,
    },
    /// Benchmarks.
    Bench {
        #[command(subcommand)]
        which: Bench,
    },
}

#[derive(Subcommand, Debug)]
enum Bench {
    /// The dense-bed benchmark (bench/dense-bed/README.md), 1 and 2 threads.
    DenseBed {
        /// Also run the LIGGGHTS peer.
        #[arg(long)]
        peer: bool,
        /// Steps per run.
        #[arg(long, default_value_t = dense_bed::STEPS)]
        steps: u64,
        /// Runs of each kind (medians are reported).
        #[arg(long, default_value_t = 1)]
        repeats: usize,
    },
    /// Cost of a bed with 1.2 mm fragments beside the feed sizes, against the plain bed.
    Fragments {
        /// Worker threads.
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// One particle in this many is replaced by fragments.
        #[arg(long, default_value_t = 20)]
        every: usize,
        /// Steps per run.
        #[arg(long, default_value_t = 1000)]
        steps: u64,
        /// Runs per bed (medians are reported).
        #[arg(long, default_value_t = 3)]
        repeats: usize,
    },
    /// Cost per particle-step and memory from 2·10⁴ to 10⁶ particles.
    Scaling {
        /// Worker threads.
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// Particle-steps per size and round.
        #[arg(long, default_value_t = 8e7)]
        particle_steps: f64,
        /// Rounds over all sizes (medians are reported).
        #[arg(long, default_value_t = 3)]
        repeats: usize,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match dispatch(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // The whole chain on one line, without a backtrace even when RUST_BACKTRACE is set.
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn dispatch(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Run {
            scene,
            until,
            threads,
            final_particles,
            summary,
        } => run_command(
            &scene,
            until,
            threads,
            final_particles.as_deref(),
            summary.as_deref(),
        ),
        Command::Check { scene } => check_command(&scene),
        Command::Bench { which } => match which {
            Bench::DenseBed {
                peer,
                steps,
                repeats,
            } => dense_bed::run_cli(peer, steps, repeats),
            Bench::Fragments {
                threads,
                every,
                steps,
                repeats,
            } => scaling::fragments_cli(threads, every, steps, repeats),
            Bench::Scaling {
                threads,
                particle_steps,
                repeats,
            } => scaling::run_cli(threads, particle_steps, repeats),
        },
    }
}

/// Loads and builds a scene, printing its warnings on stderr.
fn load(path: &Path) -> Result<BuiltScene> {
    let built = Scene::load(path)?.build()?;
    for w in &built.warnings {
        eprintln!("warning: {w}");
    }
    Ok(built)
}

fn run_command(
    path: &Path,
    until: Option<f64>,
    threads: Option<usize>,
    final_particles: Option<&Path>,
    summary_path: Option<&Path>,
) -> Result<()> {
    if let Some(t) = until {
        if !(t.is_finite() && t >= 0.0) {
            bail!("--until must be a time ≥ 0 in seconds, got {t}");
        }
    }
    if threads == Some(0) {
        bail!("--threads must be at least 1");
    }
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        builder = builder.num_threads(n);
    }
    let pool = builder.build().context("building the thread pool")?;
    let mut scene = load(path)?;
    let options = RunOptions {
        until_s: until,
        progress: true,
        threads: pool.current_num_threads(),
    };
    let name = path.display().to_string();
    let summary = pool.install(|| run(&mut scene, &name, &options));
    if let Some(out) = final_particles {
        write_final_particles(&scene, out)
            .with_context(|| format!("writing final particles to `{}`", out.display()))?;
    }
    if let Some(out) = summary_path {
        std::fs::write(out, summary.to_json() + "\n")
            .with_context(|| format!("writing the summary to `{}`", out.display()))?;
    }
    if let Some(e) = &summary.error {
        bail!("{name}: run failed after {} steps: {e}", summary.steps);
    }
    eprintln!(
        "{name}: {} steps to t = {:.6} s in {:.1} s, {} → {} particles",
        summary.steps,
        summary.simulated_time_s,
        summary.wall_time_s,
        summary.particles_start,
        summary.particles_end
    );
    Ok(())
}

fn check_command(path: &Path) -> Result<()> {
    let scene = load(path)?;
    let dem = &scene.dem;
    let mut kinds: Vec<(&str, usize)> = Vec::new();
    for w in dem.walls() {
        let kind = match w.shape {
            WallShape::Plane(_) => "plane",
            WallShape::Polygon(_) => "polygon",
            WallShape::Roll(_) => "roll",
            WallShape::Flange(_) => "flange",
            WallShape::Mesh(_) => "mesh",
        };
        match kinds.iter_mut().find(|k| k.0 == kind) {
            Some(k) => k.1 += 1,
            None => kinds.push((kind, 1)),
        }
    }
    let kinds: Vec<String> = kinds.iter().map(|(k, n)| format!("{n} {k}")).collect();
    let dt = dem.config().dt_s;
    let steps = (scene.duration_s / dt).round();
    println!("{}: OK", path.display());
    println!(
        "  {} particles, {} factories, {} outlets, {} bodies, {} walls{}",
        dem.particles().len(),
        dem.factories().len(),
        dem.outlets().len(),
        dem.body_names().len(),
        dem.walls().len(),
        if kinds.is_empty() {
            String::new()
        } else {
            format!(" ({})", kinds.join(", "))
        }
    );
    if scene.rayleigh_time_s.is_finite() {
        println!(
            "  dt = {dt:.3e} s = {:.1} % of the Rayleigh time {:.3e} s",
            100.0 * dt / scene.rayleigh_time_s,
            scene.rayleigh_time_s
        );
    } else {
        println!("  dt = {dt:.3e} s (no particles: no Rayleigh time)");
    }
    println!(
        "  duration {} s = {steps:.0} steps, skin {:.3e} m",
        scene.duration_s,
        dem.config().skin_m
    );
    Ok(())
}
