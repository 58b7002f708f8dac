//! Scaling and memory of the DEM on dense beds of 2·10⁴ to 10⁶ particles: the settled
//! dense-bed tile (bench/dense-bed) repeated side by side in x and y inside one box, so every
//! size has the same packing, contacts and physics per particle.

use std::time::Instant;

use anyhow::{Context, Result};
use glam::DVec3;
use serde_json::json;

use super::dense_bed::{self, BedParticle};

/// Edge of one bed tile, m (the dense bed's box is ±0.1 m).
const TILE_M: f64 = 0.2;

/// `nx × ny` tiles of the dense bed, centred on the origin.
pub fn tiled_bed(tile: &[BedParticle], nx: usize, ny: usize) -> Vec<BedParticle> {
    let mut bed = Vec::with_capacity(tile.len() * nx * ny);
    for ix in 0..nx {
        for iy in 0..ny {
            let shift = DVec3::new(
                (ix as f64 - 0.5 * (nx as f64 - 1.0)) * TILE_M,
                (iy as f64 - 0.5 * (ny as f64 - 1.0)) * TILE_M,
                0.0,
            );
            bed.extend(tile.iter().map(|p| BedParticle {
                position_m: p.position_m + shift,
                ..*p
            }));
        }
    }
    bed
}

/// Peak resident set size of this process so far, bytes (Linux `VmHWM`).
pub fn peak_rss_bytes() -> Result<u64> {
    let status =
        std::fs::read_to_string("/proc/self/status").context("reading /proc/self/status")?;
    let line = status
        .lines()
        .find(|l| l.starts_with("VmHWM:"))
        .context("no VmHWM line in /proc/self/status")?;
    let kib: u64 = line
        .split_whitespace()
        .nth(1)
        .context("malformed VmHWM line")?
        .parse()
        .context("malformed VmHWM value")?;
    Ok(kib * 1024)
}

/// Cost of one size: seconds per particle-step on `threads` threads, after one warm-up interval.
fn cost_per_particle_step(bed: &[BedParticle], steps: u64, threads: usize) -> Result<(f64, usize)> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    pool.install(|| {
        let (nx, ny) = tiles_for(bed.len());
        let mut dem =
            dense_bed::build_in_box(bed, 0.5 * TILE_M * nx as f64, 0.5 * TILE_M * ny as f64)?;
        let dt = dem.config().dt_s;
        dem.advance(10.0 * dt)?;
        let clock = Instant::now();
        dem.advance(steps as f64 * dt)?;
        let seconds = clock.elapsed().as_secs_f64();
        Ok((
            seconds / (steps as f64 * bed.len() as f64),
            dem.pair_count(),
        ))
    })
}

fn tiles_for(n: usize) -> (usize, usize) {
    match n / 20_000 {
        1 => (1, 1),
        5 => (5, 1),
        50 => (10, 5),
        t => (t, 1),
    }
}

/// `hpgr bench scaling`: cost per particle-step at 2·10⁴, 10⁵ and 10⁶ particles, `repeats`
/// rounds of all three sizes in increasing order (so the machine's drift affects every size
/// alike), medians reported; and the peak RSS per particle of the 10⁶ bed (the largest run sets
/// the process peak). Prints one JSON line.
pub fn run_cli(threads: usize, particle_steps: f64, repeats: usize) -> Result<()> {
    let tile = dense_bed::read_bed()?;
    let sizes = [(1, 1), (5, 1), (10, 5)];
    let beds: Vec<Vec<BedParticle>> = sizes
        .iter()
        .map(|&(nx, ny)| tiled_bed(&tile, nx, ny))
        .collect();
    let mut costs = vec![Vec::new(); sizes.len()];
    for round in 0..repeats.max(1) {
        for (b, bed) in beds.iter().enumerate() {
            let steps = ((particle_steps / bed.len() as f64).round() as u64).max(20);
            let (cost, pairs) = cost_per_particle_step(bed, steps, threads)?;
            eprintln!(
                "round {round}: {} particles, {steps} steps: {:.1} ns per particle-step, {pairs} pairs",
                bed.len(),
                cost * 1e9,
            );
            costs[b].push(cost);
        }
    }
    let rss = peak_rss_bytes()?;
    let median_ns: Vec<f64> = costs
        .into_iter()
        .map(|c| dense_bed::median(c) * 1e9)
        .collect();
    let n_big = beds[2].len();
    eprintln!(
        "peak RSS {:.0} MiB ({:.0} bytes per particle of the largest bed)",
        rss as f64 / (1024.0 * 1024.0),
        rss as f64 / n_big as f64
    );
    println!(
        "{}",
        json!({
            "threads": threads,
            "repeats": repeats.max(1),
            "median_ns_per_particle_step": beds
                .iter()
                .zip(&median_ns)
                .map(|(bed, ns)| (bed.len().to_string(), json!(ns)))
                .collect::<serde_json::Map<_, _>>(),
            "cost_ratio_1e5": median_ns[1] / median_ns[0],
            "cost_ratio_1e6": median_ns[2] / median_ns[0],
            "peak_rss_bytes_per_particle_1e6": rss as f64 / n_big as f64,
        })
    );
    Ok(())
}
