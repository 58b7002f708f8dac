//! `hpgr bench nip-peer` on a tiny case (bench/nip-peer/README.md): the hpgr side holds the gap
//! and accounts for every kilogram; with LIGGGHTS installed, both codes run the same first
//! 50 ms of the 6 mm nip and their separating forces agree while the bed lands on the rolls.

use std::process::Command;

use hpgr_bridge::bench::nip_peer::{
    packing, prepare, run_case, run_hpgr, window_means, NipCase, NipSettings, Rolling,
};
use hpgr_bridge::machine::generate::FLOATING_ROLL;

/// The tiny case: the quick fill (1 kg), 50 ms, 6 mm, no rolling resistance.
const CASE: NipCase = NipCase {
    gap_mm: 6.0,
    rolling: Rolling::None,
};

fn tiny() -> NipSettings {
    NipSettings {
        duration_s: 0.05,
        window_start_s: 0.025,
        ..NipSettings::QUICK
    }
}

#[test]
fn the_hpgr_side_holds_the_gap_and_accounts_for_the_mass() {
    let mut prepared = prepare(CASE).unwrap();
    let g = prepared.geometry.clone();
    // The case's gap between the roll surfaces, m.
    let gap_m = g.floating_x_m - g.fixed_x_m - 2.0 * g.roll_radius_m;
    assert!((gap_m - 6e-3).abs() < 1e-12, "gap {gap_m} m");
    let grains = packing(&g, &prepared.materials, 0.3);
    let initial_kg: f64 = grains
        .iter()
        .map(|p| prepared.materials.ore_density_kg_m3 * hpgr_dem::sphere_volume_m3(p.diameter_m))
        .sum();
    let settings = NipSettings {
        fill_kg: 0.3,
        duration_s: 0.03,
        ..tiny()
    };
    let (samples, _wall_s) = run_hpgr(&mut prepared, &grains, &settings).unwrap();
    assert_eq!(samples.len(), 30, "one sample per ms");
    let dem = &prepared.dem;
    let floating = dem
        .body_names()
        .iter()
        .position(|n| n == FLOATING_ROLL)
        .unwrap();
    let body = &dem.bodies()[floating];
    // Held: no press, no MBD unit moves the floating roll; it turns at the roll speed.
    assert!(
        (body.position_m.x - g.floating_x_m).abs() < 1e-12,
        "the floating roll moved to {}",
        body.position_m.x
    );
    assert!((body.spin_rad_s.y + g.spin_rad_s).abs() < 1e-12);
    // Mass balance: what is in the slice plus what the outlet removed is the packing, and the
    // passed mass is what lies below the gap plane plus what was removed (1e-12 relative).
    let p = dem.particles();
    let in_slice_kg: f64 = p.mass_kg.iter().sum();
    let removed_kg: f64 = dem.removed_mass_kg().iter().sum();
    assert!(
        (in_slice_kg + removed_kg - initial_kg).abs() < 1e-12 * initial_kg,
        "{in_slice_kg} + {removed_kg} ≠ {initial_kg} kg"
    );
    let below_kg: f64 = (0..p.len())
        .filter(|&i| p.position_m[i].z < 0.0)
        .map(|i| p.mass_kg[i])
        .sum();
    let last = samples.last().unwrap();
    assert!((last.passed_kg - below_kg - removed_kg).abs() < 1e-12 * initial_kg);
    // The packing starts at rest clear of every wall: nothing touches the rolls in the first
    // millisecond (free fall closes at most g t²/2 = 4.9 µm of the 0.2 mm clearance).
    assert_eq!(samples[0].separating_force_n, 0.0);
}

/// With LIGGGHTS installed (the project's CI installs it), both codes run the tiny case from the
/// same packing. Over 25–50 ms the bed lands on the rolls and the nip has not yet drawn it in:
/// measured 2026-12-22 (bench/nip-peer/README.md) 17.1 against 17.0 kN/m (0.6 %), checked to
/// TOLERANCE; after 0.15 s the two jammed beds part ways (within 30 % per 25 ms bin, README), so
/// a tiny case checks this first window.
#[test]
fn hpgr_and_liggghts_agree_while_the_bed_lands() {
    const TOLERANCE: f64 = 0.05;
    if Command::new("liggghts")
        .args(["-log", "none", "-h"])
        .output()
        .is_err()
    {
        eprintln!("liggghts is not installed: the peer half of this test is skipped");
        return;
    }
    let settings = tiny();
    let dir = std::env::temp_dir().join(format!("hpgr-nip-peer-test-{}", std::process::id()));
    let r = run_case(CASE, &settings, &dir).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let g = prepare(CASE).unwrap().geometry;
    let (len, spin) = (g.length_m(), g.spin_rad_s);
    let (t0, t1) = (settings.window_start_s, settings.duration_s);
    let h = window_means(&r.hpgr, t0, t1, len, spin).unwrap();
    let l = window_means(&r.liggghts, t0, t1, len, spin).unwrap();
    let ratio = h.force_kn_per_m / l.force_kn_per_m;
    eprintln!(
        "force 25–50 ms: hpgr {:.2} kN/m, LIGGGHTS {:.2} kN/m, ratio {ratio:.3}",
        h.force_kn_per_m, l.force_kn_per_m
    );
    assert!(l.force_kn_per_m > 1.0, "LIGGGHTS' bed has not landed");
    assert!(
        (ratio - 1.0).abs() < TOLERANCE,
        "hpgr/LIGGGHTS force ratio {ratio}"
    );
}
