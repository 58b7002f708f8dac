//! The dense-bed benchmark (bench/dense-bed/README.md): 20 000 settled ore spheres in a
//! 0.2 × 0.2 m box, 20 000 steps, the same walls and parameters as the LIGGGHTS peer.

use std::io::Read;
use std::time::Instant;

use serde_json::json;

use anyhow::{bail, Context, Result};
use glam::DVec3;
use hpgr_dem::wall::Plane;
use hpgr_dem::{
    BodySpec, BodyState, Dem, DemConfig, Interaction, Material, MaterialTable, NewParticle,
    RollingModel, Wall, WallShape,
};

/// The settled bed (id, diameter_m, density_kg_m3, x_m, y_m, z_m), gzip-compressed.
const BED_CSV_GZ: &[u8] = include_bytes!("../../../bench/dense-bed/dense_bed.csv.gz");

/// Steps of the benchmark as specified.
pub const STEPS: u64 = 20_000;

/// One sphere of the bed file.
#[derive(Clone, Copy, Debug)]
pub struct BedParticle {
    /// Diameter, m.
    pub diameter_m: f64,
    /// Density, kg/m³.
    pub density_kg_m3: f64,
    /// Centre, m.
    pub position_m: DVec3,
}

/// Reads the shipped bed.
pub fn read_bed() -> Result<Vec<BedParticle>> {
    let mut text = String::new();
    flate2::read::GzDecoder::new(BED_CSV_GZ)
        .read_to_string(&mut text)
        .context("decompressing dense_bed.csv.gz")?;
    let mut bed = Vec::new();
    for (line_no, line) in text.lines().enumerate().skip(1) {
        let v: Vec<f64> = line
            .split(',')
            .map(|s| s.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .with_context(|| format!("dense_bed.csv line {}: not numbers", line_no + 1))?;
        if v.len() != 6 {
            bail!("dense_bed.csv line {}: expected 6 columns", line_no + 1);
        }
        bed.push(BedParticle {
            diameter_m: v[1],
            density_kg_m3: v[2],
            position_m: DVec3::new(v[3], v[4], v[5]),
        });
    }
    Ok(bed)
}

/// Time step of the benchmark, s.
pub const DT_S: f64 = 2.0e-6;

/// The benchmark scene: ore bed, five steel planes, Hertz–Mindlin with constant-torque rolling
/// friction, dt 2 µs, skin 1.6 mm.
pub fn build(bed: &[BedParticle]) -> Result<Dem> {
    build_in_box(bed, 0.1, 0.1, DT_S)
}

/// The benchmark scene with side walls at x = ±`half_x_m`, y = ±`half_y_m` and time step `dt_s`.
pub fn build_in_box(bed: &[BedParticle], half_x_m: f64, half_y_m: f64, dt_s: f64) -> Result<Dem> {
    build_box(bed, half_x_m, half_y_m, dt_s, false)
}

/// Name of the body that carries the x+ wall in [`build_box`] with `plate_body`.
pub const PLATE_BODY: &str = "plate";

/// The benchmark scene in a box as [`build_in_box`]; with `plate_body` the x+ wall is attached
/// (at its origin) to a second body, [`PLATE_BODY`], at x = `half_x_m`, for a coupled run.
pub fn build_box(
    bed: &[BedParticle],
    half_x_m: f64,
    half_y_m: f64,
    dt_s: f64,
    plate_body: bool,
) -> Result<Dem> {
    let ore = Material {
        name: "ore".into(),
        density_kg_m3: 3011.0,
        youngs_modulus_pa: 5.0e9,
        poisson_ratio: 0.25,
    };
    let steel = Material {
        name: "steel".into(),
        density_kg_m3: 7800.0,
        youngs_modulus_pa: 2.1e11,
        poisson_ratio: 0.3,
    };
    let materials = MaterialTable::new(vec![ore, steel], |a, b| {
        Some(if a == 0 && b == 0 {
            Interaction {
                restitution: 0.20,
                friction: 0.55,
                rolling_friction: 0.51,
            }
        } else {
            Interaction {
                restitution: 0.15,
                friction: 0.49,
                rolling_friction: 0.47,
            }
        })
    })?;
    let config = DemConfig {
        gravity_m_s2: DVec3::new(0.0, 0.0, -9.81),
        dt_s,
        skin_m: 0.0016,
        rolling: RollingModel::ConstantTorque,
        periodic: None,
        resort_every_rebuilds: 20,
    };
    let planes = [
        ("floor", DVec3::ZERO, DVec3::Z),
        ("x-", DVec3::new(-half_x_m, 0.0, 0.0), DVec3::X),
        ("x+", DVec3::new(half_x_m, 0.0, 0.0), DVec3::NEG_X),
        ("y-", DVec3::new(0.0, -half_y_m, 0.0), DVec3::Y),
        ("y+", DVec3::new(0.0, half_y_m, 0.0), DVec3::NEG_Y),
    ];
    let walls = planes
        .iter()
        .map(|&(name, point, normal)| {
            let on_plate = plate_body && name == "x+";
            Ok(Wall {
                name: name.to_string(),
                body: usize::from(on_plate),
                material: 1,
                shape: WallShape::Plane(
                    Plane::new(if on_plate { DVec3::ZERO } else { point }, normal)
                        .map_err(|e| anyhow::anyhow!(e))?,
                ),
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let mut bodies = vec![BodySpec {
        name: "box".into(),
        state: BodyState::at_rest(DVec3::ZERO),
    }];
    if plate_body {
        bodies.push(BodySpec {
            name: PLATE_BODY.into(),
            state: BodyState::at_rest(DVec3::new(half_x_m, 0.0, 0.0)),
        });
    }
    let mut dem = Dem::new(config, materials, bodies, walls)?;
    for p in bed {
        if (p.density_kg_m3 - 3011.0).abs() > 1e-9 {
            bail!("dense bed: unexpected density {}", p.density_kg_m3);
        }
        dem.add_particle(&NewParticle {
            radius_m: 0.5 * p.diameter_m,
            material: 0,
            position_m: p.position_m,
            velocity_m_s: DVec3::ZERO,
            spin_rad_s: DVec3::ZERO,
        })?;
    }
    Ok(dem)
}

/// What one project run of the benchmark measured.
#[derive(Clone, Debug)]
pub struct ProjectRun {
    /// Threads used.
    pub threads: usize,
    /// Steps run.
    pub steps: u64,
    /// Particles.
    pub particles: usize,
    /// Wall time of the stepping, s.
    pub stepping_s: f64,
    /// Mean particle displacement over the run, m.
    pub mean_displacement_m: f64,
    /// Total vertical force of the five walls (mean over the last 1000 steps) over the bed's
    /// weight.
    pub wall_force_over_weight: f64,
    /// Kinetic energy at the end, J.
    pub kinetic_energy_j: f64,
    /// Neighbour rebuilds during the run.
    pub rebuilds: u64,
}

impl ProjectRun {
    /// Particle-steps per second.
    pub fn particle_steps_per_s(&self) -> f64 {
        (self.steps as f64 * self.particles as f64) / self.stepping_s
    }
}

/// Runs the project side for `steps` steps on `threads` threads.
pub fn run_project(bed: &[BedParticle], steps: u64, threads: usize) -> Result<ProjectRun> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("building the thread pool")?;
    pool.install(|| {
        let mut dem = build(bed)?;
        let start_positions: Vec<(u64, DVec3)> = {
            let p = dem.particles();
            p.id.iter()
                .copied()
                .zip(p.position_m.iter().copied())
                .collect()
        };
        let dt = dem.config().dt_s;
        let tail = steps.min(1000);
        let clock = Instant::now();
        dem.advance((steps - tail) as f64 * dt)?;
        let report = dem.advance(tail as f64 * dt)?;
        let stepping_s = clock.elapsed().as_secs_f64();
        let p = dem.particles();
        let mut by_id = vec![DVec3::ZERO; start_positions.len()];
        for (id, x) in &start_positions {
            by_id[*id as usize] = *x;
        }
        let total_displacement: f64 = (0..p.len())
            .map(|i| (p.position_m[i] - by_id[p.id[i] as usize]).length())
            .sum();
        let weight_n = p.total_mass_kg() * 9.81;
        Ok(ProjectRun {
            threads,
            steps,
            particles: p.len(),
            stepping_s,
            mean_displacement_m: total_displacement / p.len() as f64,
            wall_force_over_weight: -report.wrench[0].force_n.z / weight_n,
            kinetic_energy_j: p.kinetic_energy_j(),
            rebuilds: dem.rebuild_count(),
        })
    })
}

/// The equal-physics check of bench/dense-bed/README.md for one project run: the bed barely
/// moved (mean displacement below 0.1 mm), the walls carry the bed's weight within 3 %, and the
/// kinetic energy is within a factor of 2 of the peer's (when the peer ran).
pub fn equal_physics(run: &ProjectRun, peer_kinetic_energy_j: Option<f64>) -> bool {
    let still = run.mean_displacement_m < 1e-4;
    let weight = (run.wall_force_over_weight - 1.0).abs() <= 0.03;
    let energy = peer_kinetic_energy_j.is_none_or(|peer| {
        let ratio = run.kinetic_energy_j / peer;
        (0.5..=2.0).contains(&ratio)
    });
    still && weight && energy
}

/// `hpgr bench dense-bed`: the project side with 1 and 2 threads (and the peer with `peer`),
/// `repeats` times each, interleaved; prints each run, then one JSON line of medians.
pub fn run_cli(peer: bool, steps: u64, repeats: usize) -> Result<()> {
    if steps < 2 {
        bail!("--steps must be at least 2, got {steps}");
    }
    let bed = read_bed()?;
    let mut one = Vec::new();
    let mut two = Vec::new();
    let mut peer_runs = Vec::new();
    for round in 0..repeats.max(1) {
        for threads in [1, 2] {
            let run = run_project(&bed, steps, threads)?;
            eprintln!(
                "round {round}: project {threads} thread(s): {:.4e} particle-steps/s ({:.2} s, \
                 {} rebuilds, mean displacement {:.3e} m, walls/weight {:.4}, KE {:.3e} J)",
                run.particle_steps_per_s(),
                run.stepping_s,
                run.rebuilds,
                run.mean_displacement_m,
                run.wall_force_over_weight,
                run.kinetic_energy_j
            );
            if threads == 1 {
                one.push(run)
            } else {
                two.push(run)
            }
        }
        if peer {
            let run = super::liggghts::run(steps)?;
            eprintln!(
                "round {round}: liggghts 1 rank: {:.4e} particle-steps/s ({:.2} s, KE {:.3e} J)",
                run.particle_steps_per_s(),
                run.loop_time_s,
                run.kinetic_energy_j
            );
            peer_runs.push(run);
        }
    }
    let project1 = median(one.iter().map(ProjectRun::particle_steps_per_s).collect());
    let project2 = median(two.iter().map(ProjectRun::particle_steps_per_s).collect());
    let peer_rate = (!peer_runs.is_empty())
        .then(|| median(peer_runs.iter().map(|r| r.particle_steps_per_s()).collect()));
    let peer_ke = (!peer_runs.is_empty())
        .then(|| median(peer_runs.iter().map(|r| r.kinetic_energy_j).collect()));
    let deterministic = one
        .iter()
        .chain(two.iter())
        .all(|r| r.kinetic_energy_j == one[0].kinetic_energy_j);
    let physics = one
        .iter()
        .chain(two.iter())
        .all(|r| equal_physics(r, peer_ke));
    let line = json!({
        "steps": steps,
        "particles": one[0].particles,
        "repeats": repeats.max(1),
        "project_threads1": project1,
        "project_threads2": project2,
        "liggghts_1rank": peer_rate,
        "ratio_threads1": peer_rate.map(|p| project1 / p),
        "ratio_threads2": peer_rate.map(|p| project2 / p),
        "equal_physics": physics,
        "bit_identical_1_vs_2_threads": deterministic,
        "project_kinetic_energy_j": one[0].kinetic_energy_j,
        "liggghts_kinetic_energy_j": peer_ke,
    });
    println!("{line}");
    Ok(())
}

/// Median of `v` (mean of the middle two for an even count).
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}
