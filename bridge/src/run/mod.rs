//! Pure-DEM runs of a scene: bodies follow their prescribed constant velocities, the solver
//! advances in intervals of `simulation.progress_interval_steps` steps, and the run ends in a
//! [`RunSummary`] (also when the state becomes non-finite part way).

use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

use glam::DVec3;
use hpgr_dem::{BodyMotion, BodyState, Wrench};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use crate::scene::particle_csv::final_particles_csv;
use crate::scene::BuiltScene;

/// How to run a scene.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Run up to this simulated time instead of `simulation.duration_s`, s.
    pub until_s: Option<f64>,
    /// Show a progress bar on stderr (hidden anyway when stderr is not a terminal).
    pub progress: bool,
    /// Threads of the rayon pool the run is in, for the summary (0: unknown).
    pub threads: usize,
}

/// What one factory inserted.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct FactorySummary {
    /// Mass inserted, kg.
    pub inserted_kg: f64,
    /// Particles inserted.
    pub inserted_count: u64,
    /// Mass owed at the last insertion that could not be placed, kg.
    pub unplaced_kg: f64,
}

/// What one outlet removed.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct OutletSummary {
    /// Mass removed, kg.
    pub removed_kg: f64,
    /// Particles removed.
    pub removed_count: u64,
}

/// The mean wrench on one body over the run (impulse over simulated time).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct BodySummary {
    /// Mean force, N.
    pub mean_force_n: [f64; 3],
    /// Mean torque about the body origin, without rolling resistance, N·m.
    pub mean_torque_nm: [f64; 3],
    /// Mean torque of rolling resistance alone, N·m.
    pub mean_rolling_torque_nm: [f64; 3],
}

/// The machine-readable result of a run (`hpgr run --summary`).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct RunSummary {
    /// The scene file.
    pub scene: String,
    /// Steps taken by this run.
    pub steps: u64,
    /// Time step, s.
    pub dt_s: f64,
    /// Simulated time at the end, s.
    pub simulated_time_s: f64,
    /// Wall-clock time of the stepping, s.
    pub wall_time_s: f64,
    /// Threads of the pool (0: unknown).
    pub threads: usize,
    /// Particles at the start.
    pub particles_start: usize,
    /// Particles at the end.
    pub particles_end: usize,
    /// Neighbour rebuilds during the run.
    pub rebuilds: u64,
    /// Per factory, by name.
    pub factories: BTreeMap<String, FactorySummary>,
    /// Per outlet, by name.
    pub outlets: BTreeMap<String, OutletSummary>,
    /// Per body, by name: mean wrench over the completed intervals.
    pub bodies: BTreeMap<String, BodySummary>,
    /// Why the run stopped early (`null` when it completed).
    pub error: Option<String>,
}

impl RunSummary {
    /// The summary as pretty-printed JSON.
    pub fn to_json(&self) -> String {
        // A struct of numbers, strings and maps with string keys always serialises.
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }
}

/// Runs `scene` from its current time to `until_s` (or its duration) in the current rayon pool;
/// `scene_name` labels the summary. A failure mid-run (a non-finite state) ends the run early
/// with the message in [`RunSummary::error`]; the solver keeps the state it failed in.
pub fn run(scene: &mut BuiltScene, scene_name: &str, options: &RunOptions) -> RunSummary {
    let dem = &mut scene.dem;
    let dt = dem.config().dt_s;
    let end_s = options.until_s.unwrap_or(scene.duration_s);
    let total_steps = ((end_s - dem.time_s()) / dt).round().max(0.0) as u64;
    let interval = scene.progress_interval_steps.max(1);
    let particles_start = dem.particles().len();
    let steps_start = dem.step_count();
    let rebuilds_start = dem.rebuild_count();
    let n_bodies = dem.bodies().len();
    let mut impulse = vec![Wrench::default(); n_bodies];
    let mut impulse_time_s = 0.0;
    let mut error = None;

    let bar = if options.progress {
        let bar = ProgressBar::new(total_steps);
        bar.set_style(
            ProgressStyle::with_template(
                "{elapsed_precise} {bar:30} {pos}/{len} steps {per_sec} ETA {eta} {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        bar.enable_steady_tick(Duration::from_millis(500));
        bar
    } else {
        ProgressBar::hidden()
    };
    let clock = Instant::now();
    let mut done = 0u64;
    while done < total_steps {
        let n = interval.min(total_steps - done);
        let h = n as f64 * dt;
        for (b, &(velocity, spin)) in scene.body_velocities.iter().enumerate() {
            let state = BodyState {
                velocity_m_s: velocity,
                spin_rad_s: spin,
                ..dem.bodies()[b]
            };
            if let Err(e) = dem.set_body_motion(b, BodyMotion::steady(state, h)) {
                error = Some(e.to_string());
            }
        }
        if error.is_some() {
            break;
        }
        match dem.advance(h) {
            Ok(report) => {
                for (acc, w) in impulse.iter_mut().zip(&report.wrench) {
                    acc.add_scaled(w, h);
                }
                impulse_time_s += h;
            }
            Err(e) => {
                error = Some(e.to_string());
                break;
            }
        }
        done += n;
        bar.set_position(done);
        bar.set_message(format!(
            "t = {:.4} / {:.4} s, {} particles",
            dem.time_s(),
            end_s,
            dem.particles().len()
        ));
    }
    let wall_time_s = clock.elapsed().as_secs_f64();
    bar.finish_and_clear();

    let mean = |v: DVec3| {
        if impulse_time_s > 0.0 {
            (v / impulse_time_s).to_array()
        } else {
            [0.0; 3]
        }
    };
    let bodies = dem
        .body_names()
        .iter()
        .zip(&impulse)
        .map(|(name, w)| {
            (
                name.clone(),
                BodySummary {
                    mean_force_n: mean(w.force_n),
                    mean_torque_nm: mean(w.torque_nm),
                    mean_rolling_torque_nm: mean(w.rolling_torque_nm),
                },
            )
        })
        .collect();
    let factories = dem
        .factories()
        .iter()
        .zip(dem.factory_states())
        .map(|(spec, st)| {
            (
                spec.name.clone(),
                FactorySummary {
                    inserted_kg: st.inserted_kg(),
                    inserted_count: st.inserted_count(),
                    unplaced_kg: st.unplaced_kg(),
                },
            )
        })
        .collect();
    let outlets = dem
        .outlets()
        .iter()
        .zip(dem.outlet_states())
        .map(|(spec, st)| {
            (
                spec.name.clone(),
                OutletSummary {
                    removed_kg: st.removed_kg(),
                    removed_count: st.removed_count(),
                },
            )
        })
        .collect();
    RunSummary {
        scene: scene_name.to_string(),
        steps: dem.step_count() - steps_start,
        dt_s: dt,
        simulated_time_s: dem.time_s(),
        wall_time_s,
        threads: options.threads,
        particles_start,
        particles_end: dem.particles().len(),
        rebuilds: dem.rebuild_count() - rebuilds_start,
        factories,
        outlets,
        bodies,
        error,
    }
}

/// Writes every particle of `scene` to `path` as the final-particles CSV
/// ([`crate::scene::particle_csv::FINAL_PARTICLES_HEADER`]).
pub fn write_final_particles(scene: &BuiltScene, path: &Path) -> std::io::Result<()> {
    std::fs::write(path, final_particles_csv(scene.dem.particles()))
}
