//! The machine section: every scene of `scenes/` with a `[machine]` builds at full length and as
//! its periodic slice and runs a short slice with a complete, sane summary, which its recording
//! gives back; the generated geometry follows the settings; bad settings are refused naming
//! their key.

use std::path::{Path, PathBuf};

use glam::DVec3;
use hpgr_bridge::machine::generate::{
    CHEEK_PLATE_BODIES, FIXED_ROLL, FLOATING_ROLL, OUTLETS_BYPASS, OUTLET_ROLLS,
    STOP_STIFFNESS_N_PER_M,
};
use hpgr_bridge::machine::{expand, Generation, MachineSummary};
use hpgr_bridge::report::summary_over_window;
use hpgr_bridge::run::{run, RunOptions, RunSummary};
use hpgr_bridge::scene::schema::BoxEntry;
use hpgr_bridge::scene::{BuiltScene, Scene, SceneFile};
use hpgr_dem::{Region, Wrench};

fn scenes_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes")
}

/// The scenes of `scenes/` that describe a machine.
fn machine_scenes() -> Vec<(PathBuf, Scene)> {
    let mut out: Vec<(PathBuf, Scene)> = std::fs::read_dir(scenes_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| (p.clone(), Scene::load(&p).unwrap()))
        .filter(|(_, s)| s.file.machine.is_some())
        .collect();
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

/// Runs `built` on a one-thread pool until `after_s` past its floating roll's release.
fn run_past_release_on_one_thread(built: &mut BuiltScene, name: &str, after_s: f64) -> RunSummary {
    let until_s = built.machine.as_ref().unwrap().release_s + after_s;
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| {
            run(
                built,
                name,
                &RunOptions {
                    until_s: Some(until_s),
                    ..RunOptions::default()
                },
            )
        })
}

/// The box of the generated outlet `name`.
fn outlet_box(file: &SceneFile, name: &str) -> BoxEntry {
    let outlet = file.outlets.iter().find(|o| o.name == name).unwrap();
    outlet.region.box_.clone().unwrap()
}

fn pilot() -> Scene {
    Scene::load(&scenes_dir().join("pilot-base.toml")).unwrap()
}

#[test]
fn every_machine_scene_builds_at_full_length_and_as_a_slice() {
    let scenes = machine_scenes();
    assert!(scenes.len() >= 15, "{} machine scenes", scenes.len());
    for (path, scene) in &scenes {
        for quick in [false, true] {
            let built = scene
                .build_with(Generation { quick })
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            let layout = built.machine.expect("a machine layout");
            assert!(built.coupling.is_some(), "{}", path.display());
            assert_eq!(layout.periodic_slice, quick);
        }
    }
}

#[test]
fn the_generated_pilot_follows_its_settings() {
    let scene = pilot();
    let machine = scene.file.machine.clone().unwrap();
    let (file, layout) = expand(&scene.file, &machine, Generation::default()).unwrap();
    let body = |name: &str| file.bodies.iter().find(|b| b.name == name).unwrap();
    let (fixed, floating) = (body(FIXED_ROLL), body(FLOATING_ROLL));
    // Centre distance D + g0 to the stud tips: the 5 mm initial gap.
    let centres_m = floating.position_m[0] - fixed.position_m[0];
    assert!((centres_m - 1.005).abs() < 1e-12, "{centres_m}");
    // Peripheral speed U = ω D/2, surfaces moving down in the gap.
    assert!((fixed.angular_velocity_rad_per_s[1] - 1.0).abs() < 1e-12);
    assert!((floating.angular_velocity_rad_per_s[1] + 1.0).abs() < 1e-12);
    let wall = |name: &str| file.walls.iter().find(|w| w.name == name).unwrap();
    let roll = wall(FIXED_ROLL).roll.as_ref().unwrap();
    assert_eq!(roll.radius_m, Some(0.495), "base radius under 5 mm studs");
    let studs = roll.studs.as_ref().unwrap();
    assert!((studs.area_fraction.unwrap() - 0.35).abs() < 1e-12);
    // Cheek plates 11 mm beyond the roll ends.
    let plate = wall("cheek_plate_nds").polygon.as_ref().unwrap();
    assert!(plate
        .vertices_m
        .iter()
        .all(|v| (v[1] - 0.171).abs() < 1e-12));
    // The sensors 250 mm below the gap: the rolls' one as wide as the rolls, the bypass ones to
    // 1.25 L.
    let rolls = outlet_box(&file, OUTLET_ROLLS);
    assert_eq!(
        (rolls.min_m[1], rolls.max_m[1], rolls.max_m[2]),
        (-0.16, 0.16, -0.25)
    );
    let bypass = outlet_box(&file, OUTLETS_BYPASS[1]);
    assert_eq!((bypass.min_m[1], bypass.max_m[1]), (0.16, 0.2));
    // F = SF D L on constant cylinders, the assumed 3 t roll, the 1 mm zero gap.
    let cylinders = file.hydraulics.as_ref().unwrap().constant.as_ref().unwrap();
    assert!((cylinders.force_n - 1.12e6).abs() < 1e-6);
    let roll_entry = file.floating_roll.as_ref().unwrap();
    assert_eq!(roll_entry.mass_kg, 3000.0);
    assert!((roll_entry.zero_gap_m - 0.001).abs() < 1e-15);
    assert!((roll_entry.bearing_spacing_m - 0.72).abs() < 1e-12);
    assert!(roll_entry.skew, "the full length skews by default");
    let mut locked = machine.clone();
    locked.press.skew = false;
    let (file_locked, _) = expand(&scene.file, &locked, Generation::default()).unwrap();
    assert!(!file_locked.floating_roll.as_ref().unwrap().skew);
    // Profile bins of 5.7 mm over 1.25 L, centred.
    assert_eq!(layout.bins, 71);
    assert!((layout.bins_start_m + 0.5 * 71.0 * 0.0057).abs() < 1e-12);

    // The periodic slice: 24 mm, skew off, force, mass and fill scaled by 24/320.
    let (slice, slice_layout) = expand(&scene.file, &machine, Generation { quick: true }).unwrap();
    let periodic = slice.simulation.periodic.as_ref().unwrap();
    assert_eq!((periodic.min_m, periodic.max_m), (-0.012, 0.012));
    let f = slice
        .hydraulics
        .as_ref()
        .unwrap()
        .constant
        .as_ref()
        .unwrap()
        .force_n;
    assert!((f - 8.4e4).abs() < 1e-6, "{f}");
    let r = slice.floating_roll.as_ref().unwrap();
    assert!(!r.skew && (r.mass_kg - 225.0).abs() < 1e-9);
    assert!((slice.factories[0].keep_mass_kg.unwrap() - 3.75).abs() < 1e-12);
    assert_eq!(slice_layout.bins, 4);
    assert!((slice_layout.bin_width_m * 4.0 - 0.024).abs() < 1e-15);
}

/// A short roll's bypass sensors reach past its cheek plates: the 16 mm clearance and two 8 mm
/// feed diameters beyond each 24 mm half-length, where 1.25 L would end 6 mm past the roll.
#[test]
fn a_short_roll_counts_its_bypass() {
    let scene = Scene::load(&scenes_dir().join("pilot-base-ends.toml")).unwrap();
    let machine = scene.file.machine.clone().unwrap();
    let (file, layout) = expand(&scene.file, &machine, Generation::default()).unwrap();
    let bypass = outlet_box(&file, OUTLETS_BYPASS[1]);
    let (from_m, to_m) = (bypass.min_m[1], bypass.max_m[1]);
    assert!(
        (from_m - 0.024).abs() < 1e-12 && (to_m - 0.056).abs() < 1e-12,
        "{from_m}..{to_m}"
    );
    // The profile bins of 5.7 mm cover the same 112 mm.
    assert_eq!(layout.bins, 20);
    assert!((layout.bins_start_m + 0.5 * 20.0 * 0.0057).abs() < 1e-12);
}

#[test]
fn worn_rolls_follow_their_profile() {
    let scene = Scene::load(&scenes_dir().join("pilot-wear-parabolic-2.5.toml")).unwrap();
    let machine = scene.file.machine.clone().unwrap();
    let (file, _) = expand(&scene.file, &machine, Generation::default()).unwrap();
    let roll = file
        .walls
        .iter()
        .find(|w| w.name == FLOATING_ROLL)
        .and_then(|w| w.roll.clone())
        .unwrap();
    let profile = roll.profile_m.unwrap();
    let centre = profile[profile.len() / 2];
    assert!(centre[0].abs() < 1e-12 && (centre[1] - (0.495 - 0.0025)).abs() < 1e-12);
    let end = profile[profile.len() - 1];
    assert!((end[0] - 0.16).abs() < 1e-12 && (end[1] - 0.495).abs() < 1e-12);
    // Parabolic in between: a quarter of the way from the centre, 15/16 of the depth.
    let quarter = profile[profile.len() / 2 + (profile.len() / 2) / 2];
    let expected = 0.495 - 0.0025 * (1.0 - (2.0 * quarter[0] / 0.32).powi(2));
    assert!((quarter[1] - expected).abs() < 1e-12);
}

#[test]
fn bad_machine_settings_name_their_key() {
    let path = scenes_dir().join("pilot-base.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let cases = [
        (
            "diameter_mm = 1000.0",
            "diameter_mm = -1.0",
            "machine.rolls.diameter_mm",
        ),
        (
            "initial_gap_mm = 5.0",
            "initial_gap_mm = 0.5",
            "machine.rolls.initial_gap_mm",
        ),
        (
            "width_mm = 200.0",
            "width_mm = 2000.0",
            "machine.hopper.width_mm",
        ),
        (
            "autogenous_area_fraction = 0.65",
            "autogenous_area_fraction = 0.1",
            "machine.rolls.studs.autogenous_area_fraction",
        ),
        // These used to name what they broke: a generated wall, the gravity.
        (
            "fill_mass_kg = 50.0",
            "fill_mass_kg = 1e12",
            "machine.hopper.fill_mass_kg",
        ),
        (
            "[machine.rolls]",
            "[machine]\ntilt_deg = nan\n\n[machine.rolls]",
            "machine.tilt_deg",
        ),
    ];
    for (from, to, key) in cases {
        let scene = Scene::parse(&text.replacen(from, to, 1), &path).unwrap();
        let e = scene.build().unwrap_err();
        assert_eq!(e.key(), key, "{e}");
        assert!(e.to_string().contains("pilot-base.toml"), "{e}");
    }
    let unknown = Scene::parse(&text.replacen("zero_gap_mm", "zero_gap_m", 1), &path).unwrap_err();
    assert_eq!(unknown.key(), "machine.rolls.zero_gap_m", "{unknown}");
    let no_machine = Scene::load(&scenes_dir().join("two-spheres.toml")).unwrap();
    let e = no_machine
        .build_with(Generation { quick: true })
        .unwrap_err();
    assert_eq!(e.key(), "machine", "{e}");
}

/// Every machine scene as a narrow slice with a small hopper, until 0.05 s after the floating
/// roll's release (when the feed has fallen into the nip): the summary is complete and sane. Two
/// scenes at a time, each on one thread (a few hundred particles gain nothing from more).
#[test]
fn every_machine_scene_runs_a_short_slice_sanely() {
    let scenes = machine_scenes();
    let (first, second) = scenes.split_at(scenes.len() / 2);
    std::thread::scope(|s| {
        for half in [first, second] {
            s.spawn(move || {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(1)
                    .build()
                    .unwrap()
                    .install(|| {
                        half.iter()
                            .for_each(|(p, sc)| check_short_slice(p, sc.clone()))
                    })
            });
        }
    });
}

/// One scene of [`every_machine_scene_runs_a_short_slice_sanely`].
fn check_short_slice(path: &Path, mut scene: Scene) {
    let machine = scene.file.machine.as_mut().unwrap();
    let share = 16.0 / machine.rolls.length_mm;
    machine.quick.slice_width_mm = 16.0;
    // About 0.3 kg in the slice: enough to load the rolls, few particles.
    machine.hopper.fill_mass_kg = 0.3 / share;
    // A roll held for the whole run (pilot-base-ends) is released when the feed is in
    // the nip, as by default: this test is of the slice's sanity, not of the scene's study.
    machine.press.release_s = None;
    let zero_gap_m = 1e-3 * machine.rolls.zero_gap_mm;
    let mut built = scene.build_with(Generation { quick: true }).unwrap();
    let until_s = built.machine.as_ref().unwrap().release_s + 0.05;
    let name = path.display().to_string();
    let recording = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("machine-tests")
        .join(path.file_stem().unwrap())
        .with_extension("mcap");
    std::fs::create_dir_all(recording.parent().unwrap()).unwrap();
    let summary = run(
        &mut built,
        &name,
        &RunOptions {
            until_s: Some(until_s),
            out: Some(recording.clone()),
            ..RunOptions::default()
        },
    );
    assert_eq!(summary.error, None, "{name}");
    let m = summary
        .machine
        .unwrap_or_else(|| panic!("{name}: no machine summary"));
    // The recording gives the summary back over the same window (`hpgr summary`), the product
    // of a run with breakage included.
    let again = summary_over_window(&[&recording], m.steady_start_s, None).unwrap();
    assert_same_figures(&again, &m, &name);
    // Cut short, as by a killed run, it still gives the machine and the figures of its blocks.
    let bytes = std::fs::read(&recording).unwrap();
    let cut = recording.with_extension("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 7 / 10]).unwrap();
    let partial = summary_over_window(&[&cut], 0.0, None).unwrap();
    assert_eq!(
        partial.profile_bin_centres_m, m.profile_bin_centres_m,
        "{name}"
    );
    assert_eq!(partial.roll_length_m, m.roll_length_m, "{name}");
    assert!(partial.fed_kg.is_nan(), "{name}");
    assert!(
        partial.steady_end_s > 0.0 && partial.gap_m.is_finite(),
        "{name}"
    );
    assert_eq!(
        m.product_sieves_mm.is_empty(),
        scene.file.breakage.is_none(),
        "{name}: a product size with breakage only"
    );
    assert!(m.fed_kg > 0.25, "{name}: fed {} kg", m.fed_kg);
    assert!(
        m.mass_balance_error().abs() < 0.01,
        "{name}: fed {} kg, held {} kg, discharged {} kg",
        m.fed_kg,
        m.held_kg,
        m.discharged_kg
    );
    // Not `> 0`: in the 0.05 s after the release the feed that fell from the hopper may still
    // pass the nip faster than the rolls turn and drive them, gravity supplying the energy (on
    // the corrected contact law the industrial scenes' slices read −0.2 and −1.6 kW here).
    assert!(m.power_w.is_finite(), "{name}: power {} W", m.power_w);
    // The stop is a penalty law: it gives way by F/k under the cylinders' force.
    let give_m = 1.1 * m.cylinder_force_n / (STOP_STIFFNESS_N_PER_M * share);
    assert!(
        m.gap_ds_m >= zero_gap_m - give_m && m.gap_nds_m >= zero_gap_m - give_m,
        "{name}: gaps {} / {} m",
        m.gap_ds_m,
        m.gap_nds_m
    );
    for (field, v) in [
        ("gap", m.gap_m),
        ("throughput", m.throughput_total_kg_per_s),
        ("specific throughput", m.specific_throughput_kg_per_m3),
        ("cylinder force", m.cylinder_force_n),
    ] {
        assert!(v.is_finite() && v >= 0.0, "{name}: {field} = {v}");
    }
    assert_eq!(m.force_profile_n.len(), m.profile_bin_centres_m.len());
    assert_eq!(m.flow_profile_kg_per_s.len(), m.profile_bin_centres_m.len());
    assert!(
        m.force_profile_n.iter().sum::<f64>() > 0.0,
        "{name}: no compressive force in the profile"
    );
}

/// Every figure of `a` is `b`'s to 1e-6 relative, the window's note and steadiness aside; a
/// profile's bins to 1e-6 of the profile's largest bin. The block times are recorded to the
/// nanosecond and the blocks last about 10 ms, so each block's weight is known to 1e-7; a mean
/// of blocks of either sign (the power of a short run's first blocks: −1015.0989 W from the
/// recording, −1015.0991 W in the run, industrial-overburden), or a nearly empty bin beside full
/// ones (0.0919290 N against 0.0919289 N, pilot-wear-trapezoidal-2.5-sf4), can cancel that up by
/// a few times.
fn assert_same_figures(a: &MachineSummary, b: &MachineSummary, name: &str) {
    fn magnitude(v: &serde_json::Value) -> f64 {
        v.as_f64().map_or(0.0, f64::abs)
    }
    fn compare(a: &serde_json::Value, b: &serde_json::Value, scale: f64, at: &str, name: &str) {
        use serde_json::Value;
        match (a, b) {
            (Value::Object(x), Value::Object(y)) => {
                assert_eq!(x.len(), y.len(), "{name}: {at}");
                for (key, value) in x {
                    if key != "steady_note" && key != "steady_detected" {
                        compare(value, &y[key], 0.0, &format!("{at}.{key}"), name);
                    }
                }
            }
            (Value::Array(x), Value::Array(y)) => {
                assert_eq!(x.len(), y.len(), "{name}: {at}");
                let largest = x.iter().chain(y).map(magnitude).fold(0.0, f64::max);
                for (i, (u, v)) in x.iter().zip(y).enumerate() {
                    compare(u, v, largest, &format!("{at}[{i}]"), name);
                }
            }
            (Value::Number(x), Value::Number(y)) => {
                let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
                assert!(
                    (x - y).abs() <= 1e-6 * x.abs().max(y.abs()).max(scale) + 1e-15,
                    "{name}: {at}: {x} from the recording, {y} in the run"
                );
            }
            _ => assert_eq!(a, b, "{name}: {at}"),
        }
    }
    let (a, b) = (
        serde_json::to_value(a).unwrap(),
        serde_json::to_value(b).unwrap(),
    );
    compare(&a, &b, 0.0, "machine", name);
}

#[test]
fn segregated_feed_gives_each_half_of_the_hopper_its_sizes() {
    let scene = Scene::load(&scenes_dir().join("pilot-skew-segregated.toml")).unwrap();
    let machine = scene.file.machine.clone().unwrap();
    let (file, _) = expand(&scene.file, &machine, Generation::default()).unwrap();
    assert_eq!(file.factories.len(), 2);
    for (factory, sign, largest_mm) in [
        (&file.factories[0], -1.0, 8.0),
        (&file.factories[1], 1.0, 6.4),
    ] {
        assert!((factory.keep_mass_kg.unwrap() - 25.0).abs() < 1e-12);
        let region = factory.region.box_.as_ref().unwrap();
        let control = factory.keep_region.as_ref().unwrap().box_.as_ref().unwrap();
        // The factory and its control region lie on their side of y = 0.
        for b in [region, control] {
            let (inner, outer) = if sign < 0.0 {
                (b.max_m[1], -b.min_m[1])
            } else {
                (b.min_m[1], b.max_m[1])
            };
            assert!(inner == 0.0 && outer > 0.1, "{b:?}");
        }
        let d_max = factory
            .sizes
            .as_ref()
            .unwrap()
            .iter()
            .map(|c| c.diameter_m)
            .fold(0.0, f64::max);
        assert!((d_max - 1e-3 * largest_mm).abs() < 1e-12);
    }
    // A slice feeds the drive side's sizes alone.
    let (slice, _) = expand(&scene.file, &machine, Generation { quick: true }).unwrap();
    assert_eq!(slice.factories.len(), 1);
}

/// The spring-loaded cheek plates hang from hinges at their settings and open away from the roll
/// ends; in a narrow full-length machine with a weak preload the feed pushes them open, within
/// their stops, and the run stays sane.
#[test]
fn spring_loaded_cheek_plates_open_away_from_the_roll_ends() {
    let mut scene = Scene::load(&scenes_dir().join("pilot-cheek-plates-spring.toml")).unwrap();
    let built = scene.build_with(Generation::default()).unwrap();
    let hinges = &built.coupling.as_ref().unwrap().hinges;
    assert_eq!(hinges.len(), 2);
    let max_angle_rad = (0.020f64 / 0.450).atan();
    for (hinge, (name, side)) in hinges
        .iter()
        .zip(CHEEK_PLATE_BODIES.iter().zip([-1.0, 1.0]))
    {
        assert_eq!(built.dem.body_names()[hinge.body], *name);
        // The hinge 450 mm above the gap, on the plate's plane 2 mm beyond the roll end.
        let pivot = built.dem.bodies()[hinge.body].position_m;
        assert!(
            (pivot - DVec3::new(0.0, side * 0.162, 0.45)).length() < 1e-12,
            "{pivot}"
        );
        // A push away from the rolls at the gap's level opens the plate: torque = force × 0.45 m.
        let foot = DVec3::new(0.0, pivot.y, 0.0);
        let push = Wrench {
            torque_nm: (foot - pivot).cross(DVec3::new(0.0, side * 1000.0, 0.0)),
            ..Wrench::default()
        };
        assert!((hinge.bed_torque_n_m(&push) - 450.0).abs() < 1e-9);
        assert!((hinge.inertia_kg_m2 - 100.0 * 0.45 * 0.45 / 3.0).abs() < 1e-12);
        assert_eq!(hinge.spring.preload_n_m, 50e3);
        assert_eq!(hinge.min_angle_rad, 0.0);
        assert!((hinge.max_angle_rad - max_angle_rad).abs() < 1e-12);
    }

    // 40 mm of roll, 1 kg of feed (its chute is 399 mm high: the hinges go lower) and a preload
    // the feed's column overcomes.
    let machine = scene.file.machine.as_mut().unwrap();
    machine.rolls.length_mm = 40.0;
    machine.hopper.fill_mass_kg = 1.0;
    let spring = machine.confinement.cheek_plate_spring.as_mut().unwrap();
    spring.preload_torque_n_m = 0.5;
    spring.hinge_above_gap_mm = 350.0;
    let max_angle_rad = (0.020f64 / 0.350).atan();
    let mut built = scene.build_with(Generation::default()).unwrap();
    let plates: Vec<usize> = built
        .coupling
        .as_ref()
        .unwrap()
        .hinges
        .iter()
        .map(|h| h.body)
        .collect();
    let closed: Vec<_> = plates.iter().map(|&b| built.dem.bodies()[b]).collect();
    let summary = run_past_release_on_one_thread(&mut built, "spring plates", 0.02);
    assert_eq!(summary.error, None);
    let m = summary.machine.unwrap();
    assert!(m.mass_balance_error().abs() < 0.01, "{m:?}");
    for ((&b, start), side) in plates.iter().zip(&closed).zip([-1.0, 1.0]) {
        let now = built.dem.bodies()[b];
        let angle = now.orientation.angle_between(start.orientation);
        assert!(
            angle > 1e-4 && angle <= max_angle_rad * (1.0 + 1e-9),
            "plate {b} turned by {angle} rad"
        );
        // Its foot moved away from the roll end.
        let foot = start.to_local(DVec3::new(0.0, start.position_m.y, 0.0));
        let moved_m = side * (now.to_world(foot).y - start.to_world(foot).y);
        assert!(
            moved_m > 0.0,
            "plate {b}: the foot moved {moved_m} m outwards"
        );
    }
}

/// The equivalent overburden: the column's top 100 mm (and the head room above it) pull down by
/// p / (ρ_bulk · depth) more, across the chute.
#[test]
fn the_overburden_weighs_on_the_top_layer_of_the_column() {
    let scene = Scene::load(&scenes_dir().join("industrial-overburden.toml")).unwrap();
    let built = scene.build_with(Generation::default()).unwrap();
    let zone = built
        .dem
        .region_acceleration()
        .expect("a region acceleration");
    let want = DVec3::new(0.0, 0.0, -2920.0 / (1800.0 * 0.1));
    assert!(
        (zone.acceleration_m_s2 - want).length() < 1e-9,
        "{}",
        zone.acceleration_m_s2
    );
    let Region::Box { min_m, max_m } = zone.region else {
        panic!("a box: {:?}", zone.region)
    };
    // Across the 280 mm chute and between the cheek plates at ±(L/2 + 11 mm).
    assert!((min_m.x + 0.14).abs() < 1e-12 && (max_m.x - 0.14).abs() < 1e-12);
    assert!((max_m.y - 0.811).abs() < 1e-12 && (min_m.y + 0.811).abs() < 1e-12);
    // The layer below the fill level plus the 0.1 m head room above it.
    assert!((max_m.z - min_m.z - 0.2).abs() < 1e-12, "{min_m} {max_m}");
    // Without the key, gravity alone.
    let plain = Scene::load(&scenes_dir().join("industrial.toml")).unwrap();
    assert!(plain
        .build_with(Generation::default())
        .unwrap()
        .dem
        .region_acceleration()
        .is_none());
}

/// The walls of `scene` built at full length, by name.
fn built_wall(scene: &Scene, name: &str) -> hpgr_dem::WallShape {
    let built = scene.build().unwrap();
    let wall = built.dem.walls().iter().find(|w| w.name == name);
    wall.unwrap_or_else(|| panic!("no wall {name}"))
        .shape
        .clone()
}

/// The one touch of a sphere of `radius_m` at `centre` with `shape`.
#[track_caller]
fn one_touch(
    shape: &hpgr_dem::WallShape,
    centre: glam::DVec3,
    radius_m: f64,
) -> hpgr_dem::wall::WallTouch {
    let mut out = hpgr_dem::wall::Touches::new();
    shape.touches(centre, radius_m, &mut out);
    assert_eq!(out.len(), 1, "at {centre}: {:?}", out.as_slice());
    out.as_slice()[0]
}

/// The worn plates' groove: 15 mm deep at the gap centre, half that at half its height, none at
/// its height and outside the band between the rolls' envelopes; set back away from the rolls
/// on both sides. Sampled with a 1 mm sphere 0.4 mm in front of the expected surface, along its
/// normal: the touch lies on the expected surface point with the expected overlap.
#[test]
fn worn_cheek_plates_follow_their_groove() {
    use glam::DVec3;
    let scene = Scene::load(&scenes_dir().join("pilot-cheek-plates-worn.toml")).unwrap();
    // Plates 11 mm beyond the roll ends, L/2 = 160 mm; the groove's face slopes by 15/100.
    let plane_y = 0.171;
    let sloped = DVec3::new(0.0, 1.0, 0.15).normalize();
    let (radius, gap) = (1e-3, 4e-4);
    for (name, side) in [("cheek_plate_nds", 1.0), ("cheek_plate_ds", -1.0)] {
        let plate = built_wall(&scene, name);
        assert!(matches!(plate, hpgr_dem::WallShape::Mesh(_)), "{name}");
        // (x, z, expected depth, outward normal of the face there, towards larger |y|).
        let samples = [
            (0.0, 0.0, 0.015, sloped),
            (0.0, 0.05, 0.0075, sloped),
            // Between grid nodes, inside the band (half-width 5.0 to 5.5 mm there).
            (0.001, 0.0525, 0.015 * (1.0 - 0.525), sloped),
            (0.0, 0.1, 0.0, DVec3::Y),
            (0.0, 0.2, 0.0, DVec3::Y),
            // Outside the band: at z = 50 mm it is 5.0 mm wide on either side of x = 0.
            (0.05, 0.05, 0.0, DVec3::Y),
            (-0.3, 0.02, 0.0, DVec3::Y),
        ];
        for (x, z, depth, normal) in samples {
            let normal = DVec3::new(normal.x, side * normal.y, normal.z);
            let surface = DVec3::new(x, side * (plane_y + depth), z);
            let t = one_touch(&plate, surface - normal * gap, radius);
            assert!(
                (t.point - surface).length() < 1e-9,
                "{name} at x {x}, z {z}: {} vs {surface}",
                t.point
            );
            assert!((t.overlap_m - (radius - gap)).abs() < 1e-9, "{name}: {t:?}");
        }
    }
    // Without the groove the plates are the plain polygons of the base case.
    let plain = pilot();
    let machine = plain.file.machine.clone().unwrap();
    let (file, _) = expand(&plain.file, &machine, Generation::default()).unwrap();
    let plate = file
        .walls
        .iter()
        .find(|w| w.name == "cheek_plate_ds")
        .unwrap();
    assert!(plate.mesh.is_none());
    let v = &plate.polygon.as_ref().unwrap().vertices_m;
    assert_eq!(v.len(), 4);
    // x = ±(D/2 + g0/2 + D/2), y = −0.171, from the gap level up.
    for (vertex, (x, z_low)) in
        v.iter()
            .zip([(-1.0, true), (1.0, true), (1.0, false), (-1.0, false)])
    {
        assert!((vertex[0] - x * 1.0025).abs() < 1e-12, "{vertex:?}");
        assert!((vertex[1] + plane_y).abs() < 1e-12, "{vertex:?}");
        assert_eq!(vertex[2] == 0.0, z_low, "{vertex:?}");
    }
    let shape = built_wall(&plain, "cheek_plate_ds");
    assert!(matches!(shape, hpgr_dem::WallShape::Polygon(_)));
}

/// The studded flanges: the rolls' studs in rings from D/2 to the rim, facing the rolls; a
/// sphere resting on a stud's top is pushed back towards the roll.
#[test]
fn studded_flanges_carry_the_rolls_studs() {
    use glam::DVec3;
    let scene = Scene::load(&scenes_dir().join("pilot-flanges-studded.toml")).unwrap();
    // s = √((π 15.9²/4) / 0.35) = 23.82 mm: rings at 511.9 and 535.7 mm (≤ 550 − 7.95).
    let pitch = (std::f64::consts::PI * 0.0159_f64.powi(2) / 4.0 / 0.35).sqrt();
    for (name, y, sign) in [("flange_ds", -0.16, 1.0), ("flange_nds", 0.16, -1.0)] {
        let shape = built_wall(&scene, name);
        let hpgr_dem::WallShape::Flange(f) = &shape else {
            panic!("{name} is not a flange");
        };
        assert_eq!(f.stud_ring_counts(), &[135, 141], "{name}");
        assert!((f.stud_ring_radii_m()[0] - (0.5 + 0.5 * pitch)).abs() < 1e-12);
        assert!((f.stud_ring_radii_m()[1] - (0.5 + 1.5 * pitch)).abs() < 1e-12);
        let studs = f.studs().unwrap();
        assert_eq!(studs.facing.sign(), sign, "{name}");
        assert_eq!((studs.diameter_m, studs.height_m), (0.0159, 0.005));
        assert!((studs.covered_fraction - 0.35).abs() < 1e-12);
        // 1 mm into stud 0 of ring 0 (at azimuth 0) from the roll's side: top 5 mm out.
        let rho = f.stud_ring_radii_m()[0];
        let t = one_touch(&shape, DVec3::new(rho, y + sign * 0.007, 0.0), 0.003);
        assert_eq!(Some(t.element), f.stud_element(0, 0));
        assert!((t.overlap_m - 0.001).abs() < 1e-12, "{t:?}");
        assert!((t.normal - DVec3::Y * sign).length() < 1e-12, "{t:?}");
    }
    // The smooth scene's flanges have none.
    let smooth = Scene::load(&scenes_dir().join("pilot-flanges-smooth.toml")).unwrap();
    let hpgr_dem::WallShape::Flange(f) = built_wall(&smooth, "flange_ds") else {
        panic!("not a flange");
    };
    assert!(f.studs().is_none());
}

#[test]
fn bad_confinement_settings_name_their_key() {
    let load = |file: &str| {
        let path = scenes_dir().join(file);
        (std::fs::read_to_string(&path).unwrap(), path)
    };
    let (worn, worn_path) = load("pilot-cheek-plates-worn.toml");
    let (studded, studded_path) = load("pilot-flanges-studded.toml");
    let cases = [
        (
            &worn,
            &worn_path,
            "depth_mm = 15.0",
            "depth_mm = -1.0",
            "machine.confinement.cheek_plate_groove.depth_mm",
        ),
        (
            &worn,
            &worn_path,
            "height_mm = 100.0",
            "height_mm = 0.0",
            "machine.confinement.cheek_plate_groove.height_mm",
        ),
        (
            &worn,
            &worn_path,
            "height_mm = 100.0",
            "height_mm = 600.0",
            "machine.confinement.cheek_plate_groove.height_mm",
        ),
        (
            &worn,
            &worn_path,
            "kind = \"cheek_plates\"",
            "kind = \"flanges\"",
            "machine.confinement.cheek_plate_groove",
        ),
        (
            &studded,
            &studded_path,
            "kind = \"flanges\"",
            "kind = \"cheek_plates\"",
            "machine.confinement.flange_studs",
        ),
        (
            &studded,
            &studded_path,
            "studs = { diameter_mm",
            "# studs = { diameter_mm",
            "machine.confinement.flange_studs",
        ),
    ];
    for (text, path, from, to, key) in cases {
        assert!(text.contains(from), "{from}");
        let scene = Scene::parse(&text.replacen(from, to, 1), path).unwrap();
        let e = scene.build().unwrap_err();
        assert_eq!(e.key(), key, "{e}");
    }
}

/// The confinement variants a slice has none of, in narrow full-length machines (40 mm of roll,
/// 1 kg of feed) to 0.02 s after the release, side by side on one thread each: the studded
/// flanges, and the worn spring-loaded cheek plates (grooved meshes on hinged bodies, the preload
/// weak enough for the feed to open them). Each run ends without error, with its mass balance
/// within 1 % and the rolls drawing power.
#[test]
fn narrow_machines_run_with_studded_flanges_and_worn_spring_loaded_plates() {
    let narrow = |name: &str| {
        let mut scene = Scene::load(&scenes_dir().join(name)).unwrap();
        let machine = scene.file.machine.as_mut().unwrap();
        machine.rolls.length_mm = 40.0;
        machine.hopper.fill_mass_kg = 1.0;
        if let Some(spring) = machine.confinement.cheek_plate_spring.as_mut() {
            spring.preload_torque_n_m = 0.5;
            spring.hinge_above_gap_mm = 350.0;
        }
        (name.to_string(), scene)
    };
    let scenes = [
        narrow("pilot-flanges-studded.toml"),
        narrow("pilot-cheek-plates-worn-spring.toml"),
    ];
    std::thread::scope(|s| {
        for (name, scene) in &scenes {
            s.spawn(move || {
                let mut built = scene.build_with(Generation::default()).unwrap();
                let summary = run_past_release_on_one_thread(&mut built, name, 0.02);
                assert_eq!(summary.error, None, "{name}");
                let m = summary.machine.unwrap();
                assert!(m.fed_kg > 0.9, "{name}: fed {} kg", m.fed_kg);
                assert!(m.mass_balance_error().abs() < 0.01, "{name}: {m:?}");
                assert!(m.power_w > 0.0, "{name}: power {} W", m.power_w);
            });
        }
    });
}
