//! `hpgr bench nip-peer` (bench/nip-peer/README.md): the pilot's periodic slice with smooth
//! rolls held at a fixed gap, run in hpgr and in LIGGGHTS 3.8 from the same packing, compared
//! over the same window: separating force, drive torque and power, throughput, per metre of roll.
//!
//! The hpgr side is the machine generator's slice (`scenes/pilot-base.toml`, `--quick`) without
//! studs, feed or press: the floating roll is a body turning at the roll speed at its initial gap.
//! The LIGGGHTS side (`bench/nip-peer/nip.in`) is filled in from that generated scene.

use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use glam::DVec3;
use hpgr_dem::{Dem, NewParticle};
use serde_json::json;

use crate::machine::generate::{FIXED_ROLL, FLOATING_ROLL, OUTLET_ROLLS};
use crate::machine::Generation;
use crate::scene::schema::SceneFile;
use crate::scene::Scene;

/// The pilot base case the slice is generated from.
const PILOT_SCENE: &str = include_str!("../../../scenes/pilot-base.toml");
/// Its path in the repository (for messages only).
const PILOT_SCENE_PATH: &str = "scenes/pilot-base.toml";
/// The LIGGGHTS input with `{{NAME}}` placeholders.
const LIGGGHTS_TEMPLATE: &str = include_str!("../../../bench/nip-peer/nip.in");

/// The time step of the bench, as a fraction of the Rayleigh time of the feed's smallest class.
const NIP_DT_FRACTION: f64 = 0.2;

/// Depth of the outlet below the gap plane, mm: deep enough that the product there has left the
/// rolls, shallow enough that few particles are carried below the nip.
pub const OUTLET_DEPTH_MM: f64 = 100.0;
/// Angular size of one facet of the STL roll arcs, rad (0.25°: the chord lies at most
/// R(1 − cos(θ/2)) ≈ 2.4 µm inside the cylinder of R = 0.5 m).
pub const FACET_ANGLE_RAD: f64 = 0.25 * PI / 180.0;
/// Gap between two lattice sites beyond the largest diameter, m.
const LATTICE_CLEARANCE_M: f64 = 0.2e-3;
/// Seed of the packing's size draw.
const PACKING_SEED: u64 = 0x6e69_705f_7065_6572;

/// Rolling resistance of a case.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rolling {
    /// None (`simulation.rolling = "none"`; LIGGGHTS without `rolling_friction`).
    None,
    /// LIGGGHTS' `rolling_friction cdt` in both codes (`simulation.rolling = "cdt"`).
    Cdt,
}

impl Rolling {
    /// The scene's `simulation.rolling` value.
    pub fn scene_value(self) -> &'static str {
        match self {
            Rolling::None => "none",
            Rolling::Cdt => "cdt",
        }
    }

    /// What follows `tangential history` in LIGGGHTS' pair and wall styles.
    pub fn liggghts_keyword(self) -> &'static str {
        match self {
            Rolling::None => "",
            Rolling::Cdt => " rolling_friction cdt",
        }
    }
}

/// One comparison: a fixed gap and a rolling law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NipCase {
    /// Gap between the rolls, mm.
    pub gap_mm: f64,
    /// Rolling resistance in both codes.
    pub rolling: Rolling,
}

impl NipCase {
    /// Parses `GAP-ROLLING`, e.g. `6-none`, `3-cdt`.
    pub fn parse(text: &str) -> Result<Self> {
        let (gap, rolling) = text
            .split_once('-')
            .with_context(|| format!("case `{text}`: expected GAP_MM-ROLLING, e.g. 6-none"))?;
        let gap_mm: f64 = gap
            .parse()
            .with_context(|| format!("case `{text}`: gap `{gap}` is not a number"))?;
        let rolling = match rolling {
            "none" => Rolling::None,
            "cdt" => Rolling::Cdt,
            other => bail!("case `{text}`: rolling `{other}` is neither none nor cdt"),
        };
        Ok(Self { gap_mm, rolling })
    }

    /// Name of the case, as [`NipCase::parse`] reads it.
    pub fn name(&self) -> String {
        format!("{}-{}", self.gap_mm, self.rolling.scene_value())
    }
}

/// How long and how full each run is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NipSettings {
    /// Ore in the slice at the start, kg.
    pub fill_kg: f64,
    /// Simulated time of each run, s.
    pub duration_s: f64,
    /// Start of the compared window (it ends with the run), s.
    pub window_start_s: f64,
    /// Width of the bins of the printed time series, s.
    pub bin_s: f64,
    /// Interval between two samples, s (rounded to whole steps).
    pub sample_s: f64,
}

impl NipSettings {
    /// `--quick`: 1 kg of ore in the slice (the nip and 0.3 m of the chute above it), 0.2 s,
    /// compared over 0.1–0.2 s.
    pub const QUICK: NipSettings = NipSettings {
        fill_kg: 1.0,
        duration_s: 0.2,
        window_start_s: 0.1,
        bin_s: 0.025,
        sample_s: 1e-3,
    };

    /// The default: the pilot's fill (`fill_kg`, from [`pilot_slice_fill_kg`]), 0.4 s, compared
    /// over 0.2–0.4 s.
    pub fn full(fill_kg: f64) -> NipSettings {
        NipSettings {
            fill_kg,
            duration_s: 0.4,
            window_start_s: 0.2,
            ..Self::QUICK
        }
    }
}

/// The pilot's fill in the slice, kg: `machine.hopper.fill_mass_kg` times the slice's share of
/// the roll length (3.75 kg of 50 kg for 24 of 320 mm).
pub fn pilot_slice_fill_kg() -> Result<f64> {
    let scene = Scene::parse(PILOT_SCENE, Path::new(PILOT_SCENE_PATH))?;
    let m = scene
        .file
        .machine
        .context("the pilot scene has no [machine]")?;
    Ok(m.hopper.fill_mass_kg * m.quick.slice_width_mm / m.rolls.length_mm)
}

/// The generated slice, as both codes need it (SI).
#[derive(Clone, Debug, PartialEq)]
pub struct NipGeometry {
    /// Roll radius, m.
    pub roll_radius_m: f64,
    /// Axis of the fixed roll, x, m (negative).
    pub fixed_x_m: f64,
    /// Axis of the floating roll, x, m (positive).
    pub floating_x_m: f64,
    /// Angular speed of both rolls, rad/s (the fixed roll turns about +y, the floating about −y).
    pub spin_rad_s: f64,
    /// The periodic cell along y: min, max, m.
    pub slice_y_m: (f64, f64),
    /// Half-width of the chute, m.
    pub chute_half_width_m: f64,
    /// Lower and upper edge of the chute walls, m.
    pub chute_z_m: (f64, f64),
    /// Top of the outlet: particles below it are removed, m.
    pub outlet_z_m: f64,
    /// Time step, s.
    pub dt_s: f64,
    /// Verlet skin, m.
    pub skin_m: f64,
    /// Gravity, m/s² (along −z).
    pub gravity_m_s2: f64,
}

impl NipGeometry {
    /// Simulated roll length (the slice width), m.
    pub fn length_m(&self) -> f64 {
        self.slice_y_m.1 - self.slice_y_m.0
    }
}

/// Material data the LIGGGHTS input needs: type 1 the ore, type 2 the rolls' steel.
#[derive(Clone, Debug, PartialEq)]
pub struct NipMaterials {
    /// Young's modulus of (ore, steel), Pa.
    pub youngs_pa: [f64; 2],
    /// Poisson ratio of (ore, steel).
    pub poisson: [f64; 2],
    /// Ore density, kg/m³.
    pub ore_density_kg_m3: f64,
    /// Restitution, friction, rolling friction of the pairs ore–ore, ore–steel, steel–steel.
    pub pairs: [[f64; 3]; 3],
    /// Feed sizes: (diameter m, share by volume).
    pub sizes: Vec<(f64, f64)>,
}

/// One sphere of the shared packing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grain {
    /// Diameter, m.
    pub diameter_m: f64,
    /// Centre, m.
    pub position_m: DVec3,
}

/// A case made ready: the hpgr solver without particles, and what LIGGGHTS needs.
pub struct PreparedCase {
    /// hpgr's solver of the generated slice, no particles, no feed.
    pub dem: Dem,
    /// Geometry of the slice.
    pub geometry: NipGeometry,
    /// Materials.
    pub materials: NipMaterials,
}

/// The pilot scene's TOML for `case`: studs and breakage removed, the gap and rolling law set, the
/// outlet at [`OUTLET_DEPTH_MM`].
pub fn case_scene_text(case: NipCase) -> Result<String> {
    let mut table: toml::Table = toml::from_str(PILOT_SCENE).context("parsing the pilot scene")?;
    let section = |t: &toml::Table, key: &str| -> toml::Table {
        t.get(key)
            .and_then(|v| v.as_table())
            .cloned()
            .unwrap_or_default()
    };
    let mut sim = section(&table, "simulation");
    sim.insert("rolling".into(), case.rolling.scene_value().into());
    // The step of the documented peer runs (bench/nip-peer/README.md), which both codes take:
    // the scene's own is half that since its crushed nips (this bench's are not).
    sim.insert("dt_fraction".into(), NIP_DT_FRACTION.into());
    table.insert("simulation".into(), sim.into());
    let mut machine = section(&table, "machine");
    let mut rolls = section(&machine, "rolls");
    rolls.remove("studs");
    rolls.insert("initial_gap_mm".into(), case.gap_mm.into());
    machine.insert("rolls".into(), rolls.into());
    let mut sensors = section(&machine, "sensors");
    sensors.insert("throughput_depth_mm".into(), OUTLET_DEPTH_MM.into());
    machine.insert("sensors".into(), sensors.into());
    table.insert("machine".into(), machine.into());
    // A check of the contact law: LIGGGHTS' side has no breakage (under the source's rule it
    // would only flag pellets, but it would cost the stressing energy's accounting).
    table.remove("breakage");
    toml::to_string(&table).context("writing the case scene")
}

/// Generates the slice of `case` and builds hpgr's solver of it (no feed, no particles).
pub fn prepare(case: NipCase) -> Result<PreparedCase> {
    let path = Path::new(PILOT_SCENE_PATH);
    let scene = Scene::parse(&case_scene_text(case)?, path)?;
    let machine = scene
        .file
        .machine
        .as_ref()
        .context("the pilot scene has no [machine]")?;
    let (mut expanded, _layout) =
        crate::machine::expand(&scene.file, machine, Generation { quick: true })
            .map_err(|e| anyhow::anyhow!("{}: {}", e.key, e.message))?;
    let materials = materials_of(&scene.file)?;
    let build = |file: &SceneFile| {
        Scene {
            path: path.to_path_buf(),
            file: file.clone(),
            text: scene.text.clone(),
        }
        .build()
    };
    // The time step and skin the generated slice has (they come from the feed's sizes) …
    let with_feed = build(&expanded)?;
    expanded.simulation.dt_s = Some(with_feed.dem.config().dt_s);
    expanded.simulation.dt_fraction = None;
    expanded.simulation.skin_m = Some(with_feed.dem.config().skin_m);
    // … then the slice starts full: no feed. The floating roll is held (no MBD unit is stepped).
    expanded.factories.clear();
    let built = build(&expanded)?;
    let geometry = geometry_of(&expanded, &built.dem)?;
    Ok(PreparedCase {
        dem: built.dem,
        geometry,
        materials,
    })
}

fn materials_of(file: &SceneFile) -> Result<NipMaterials> {
    let machine = file.machine.as_ref().context("no [machine]")?;
    let ore_name = &machine.feed.material;
    let steel_name = &machine.rolls.material;
    let material = |name: &str| {
        file.materials
            .iter()
            .find(|m| m.name == name)
            .with_context(|| format!("no material `{name}`"))
    };
    let (ore, steel) = (material(ore_name)?, material(steel_name)?);
    let pair = |a: &str, b: &str| -> Result<[f64; 3]> {
        let i = file
            .interactions
            .iter()
            .find(|i| {
                (i.materials[0] == a && i.materials[1] == b)
                    || (i.materials[0] == b && i.materials[1] == a)
            })
            .with_context(|| format!("no interaction {a}–{b}"))?;
        Ok([i.restitution, i.friction, i.rolling_friction])
    };
    Ok(NipMaterials {
        youngs_pa: [ore.youngs_modulus_pa, steel.youngs_modulus_pa],
        poisson: [ore.poisson_ratio, steel.poisson_ratio],
        ore_density_kg_m3: ore.density_kg_per_m3,
        pairs: [
            pair(ore_name, ore_name)?,
            pair(ore_name, steel_name)?,
            pair(steel_name, steel_name)?,
        ],
        sizes: machine
            .feed
            .sizes
            .iter()
            .map(|s| (s.diameter_mm * 1e-3, s.fraction))
            .collect(),
    })
}

fn geometry_of(file: &SceneFile, dem: &Dem) -> Result<NipGeometry> {
    let body = |name: &str| {
        file.bodies
            .iter()
            .find(|b| b.name == name)
            .with_context(|| format!("the slice has no body `{name}`"))
    };
    let (fixed, floating) = (body(FIXED_ROLL)?, body(FLOATING_ROLL)?);
    let roll = file
        .walls
        .iter()
        .find(|w| w.name == FIXED_ROLL)
        .and_then(|w| w.roll.as_ref())
        .context("the slice has no fixed roll wall")?;
    if roll.studs.is_some() {
        bail!("the rolls of the peer check are smooth");
    }
    let chute = file
        .walls
        .iter()
        .find(|w| w.name == "hopper_floating_side")
        .and_then(|w| w.polygon.as_ref())
        .context("the slice has no chute wall")?;
    let zs = chute.vertices_m.iter().map(|v| v[2]);
    let chute_z_m = (
        zs.clone().fold(f64::INFINITY, f64::min),
        zs.fold(f64::NEG_INFINITY, f64::max),
    );
    let outlet_z_m = file
        .outlets
        .iter()
        .find(|o| o.name == OUTLET_ROLLS)
        .and_then(|o| o.region.box_.as_ref())
        .map(|b| b.max_m[2])
        .context("the slice has no outlet")?;
    let periodic = file
        .simulation
        .periodic
        .as_ref()
        .context("the slice is not periodic")?;
    let g = file.simulation.gravity_m_per_s2;
    if g[0] != 0.0 || g[1] != 0.0 || g[2] >= 0.0 {
        bail!("the peer check needs gravity along −z, got {g:?}");
    }
    Ok(NipGeometry {
        roll_radius_m: roll.radius_m.context("the roll has a profile")?,
        fixed_x_m: fixed.position_m[0],
        floating_x_m: floating.position_m[0],
        spin_rad_s: fixed.angular_velocity_rad_per_s[1],
        slice_y_m: (periodic.min_m, periodic.max_m),
        chute_half_width_m: chute.vertices_m[0][0].abs(),
        chute_z_m,
        outlet_z_m,
        dt_s: dem.config().dt_s,
        skin_m: dem.config().skin_m,
        gravity_m_s2: -g[2],
    })
}

/// A small deterministic generator (xorshift64*) for the packing's size draw.
struct Draw(u64);

impl Draw {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The shared initial packing: spheres at rest on a face-centred cubic lattice between the rolls
/// and in the chute, filled from the gap upwards until `fill_kg`, sizes drawn by the feed's volume
/// shares. Neighbouring sites stand the largest diameter plus 0.2 mm apart; the cell along y
/// divides the slice width so that the periodic images keep the lattice.
pub fn packing(geometry: &NipGeometry, materials: &NipMaterials, fill_kg: f64) -> Vec<Grain> {
    let d_max = materials.sizes.iter().map(|s| s.0).fold(0.0_f64, f64::max);
    // Number shares from volume shares.
    let weights: Vec<f64> = materials.sizes.iter().map(|s| s.1 / s.0.powi(3)).collect();
    let total_weight: f64 = weights.iter().sum();
    let mut draw = Draw(PACKING_SEED);
    let nearest = d_max + LATTICE_CLEARANCE_M;
    // FCC: nearest neighbours half a face diagonal apart.
    let cell = nearest * 2f64.sqrt();
    let (y0, y1) = geometry.slice_y_m;
    let ny = ((y1 - y0) / cell).floor().max(1.0) as usize;
    let cell_y = (y1 - y0) / ny as f64;
    let r_keep = 0.5 * d_max + LATTICE_CLEARANCE_M;
    let x_max = geometry.chute_half_width_m - r_keep;
    let nx = (x_max / cell).ceil() as i64;
    let mut grains = Vec::new();
    let mut mass = 0.0;
    let mut plane = 0usize;
    while mass < fill_kg {
        let z = r_keep + plane as f64 * 0.5 * cell;
        // The two sub-lattices of this plane: offsets (x, y) in half cells.
        let offsets = if plane % 2 == 0 {
            [(0.0, 0.0), (0.5, 0.5)]
        } else {
            [(0.5, 0.0), (0.0, 0.5)]
        };
        for (ox, oy) in offsets {
            for i in -nx..=nx {
                let x = (i as f64 + ox) * cell;
                let clear_of =
                    |centre_x: f64| (x - centre_x).hypot(z) >= geometry.roll_radius_m + r_keep;
                if x.abs() > x_max
                    || !(clear_of(geometry.fixed_x_m) && clear_of(geometry.floating_x_m))
                {
                    continue;
                }
                for j in 0..ny {
                    let u = draw.uniform() * total_weight;
                    let mut acc = 0.0;
                    let mut k = 0;
                    while k + 1 < weights.len() && acc + weights[k] < u {
                        acc += weights[k];
                        k += 1;
                    }
                    let d = materials.sizes[k].0;
                    let y = y0 + (0.25 + j as f64 + oy) * cell_y;
                    grains.push(Grain {
                        diameter_m: d,
                        position_m: DVec3::new(x, y, z),
                    });
                    mass += materials.ore_density_kg_m3 * hpgr_dem::sphere_volume_m3(d);
                }
            }
        }
        plane += 1;
    }
    grains
}

/// One sample of a run: averages over the sample's steps, the mass at its end.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// End of the sample, s.
    pub time_s: f64,
    /// Separating force on the floating roll (along +x), N.
    pub separating_force_n: f64,
    /// Torque of the bed on the fixed roll about its axis (y), N·m.
    pub fixed_torque_nm: f64,
    /// Torque of the bed on the floating roll about its axis (y), N·m.
    pub floating_torque_nm: f64,
    /// Ore that has passed the gap plane: below it or removed, kg.
    pub passed_kg: f64,
}

impl Sample {
    /// Torque the two drives supply against the bed, N·m (positive when the bed resists the
    /// rolls' turning: the fixed roll turns about +y, the floating about −y).
    pub fn drive_torque_nm(&self) -> f64 {
        -self.fixed_torque_nm + self.floating_torque_nm
    }
}

/// Runs hpgr's side on one thread: `grains` added at rest, then `duration_s` in samples; returns
/// the samples and the wall time of the stepping, s. `prepared.dem` is left at the run's end.
pub fn run_hpgr(
    prepared: &mut PreparedCase,
    grains: &[Grain],
    settings: &NipSettings,
) -> Result<(Vec<Sample>, f64)> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .context("building the thread pool")?;
    pool.install(|| {
        let dem = &mut prepared.dem;
        let g = &prepared.geometry;
        for grain in grains {
            dem.add_particle(&NewParticle {
                radius_m: 0.5 * grain.diameter_m,
                material: 0,
                position_m: grain.position_m,
                velocity_m_s: DVec3::ZERO,
                spin_rad_s: DVec3::ZERO,
            })?;
        }
        let names = dem.body_names().to_vec();
        let index = |name: &str| {
            names
                .iter()
                .position(|n| n == name)
                .with_context(|| format!("no body {name}"))
        };
        let (fixed, floating) = (index(FIXED_ROLL)?, index(FLOATING_ROLL)?);
        let sample_steps = sample_steps(g, settings);
        let samples = (settings.duration_s / (sample_steps as f64 * g.dt_s)).round() as usize;
        let clock = Instant::now();
        let mut out = Vec::with_capacity(samples);
        for _ in 0..samples {
            let report = dem.advance(sample_steps as f64 * g.dt_s)?;
            let p = dem.particles();
            let below_kg: f64 = (0..p.len())
                .filter(|&i| p.position_m[i].z < 0.0)
                .map(|i| p.mass_kg[i])
                .sum();
            let removed_kg: f64 = dem.removed_mass_kg().iter().sum();
            out.push(Sample {
                time_s: dem.time_s(),
                separating_force_n: report.wrench[floating].force_n.x,
                fixed_torque_nm: report.wrench[fixed].torque_nm.y,
                floating_torque_nm: report.wrench[floating].torque_nm.y,
                passed_kg: below_kg + removed_kg,
            });
        }
        Ok((out, clock.elapsed().as_secs_f64()))
    })
}

/// Steps per sample.
fn sample_steps(g: &NipGeometry, settings: &NipSettings) -> u64 {
    ((settings.sample_s / g.dt_s).round() as u64).max(1)
}

/// The LIGGGHTS input of a case.
pub fn liggghts_input(
    g: &NipGeometry,
    m: &NipMaterials,
    rolling: Rolling,
    settings: &NipSettings,
) -> String {
    let pairs = |k: usize| {
        // peratomtypepair 2: 1-1, 1-2, 2-1, 2-2.
        let v = [m.pairs[0][k], m.pairs[1][k], m.pairs[1][k], m.pairs[2][k]];
        v.map(|x| format!("{x:?}")).join(" ")
    };
    let sample = sample_steps(g, settings);
    let steps = (settings.duration_s / (sample as f64 * g.dt_s)).round() as u64 * sample;
    let values: [(&str, String); 16] = [
        ("SKIN_M", format!("{:?}", g.skin_m)),
        (
            "YOUNGS_PA",
            format!("{:?} {:?}", m.youngs_pa[0], m.youngs_pa[1]),
        ),
        ("POISSON", format!("{:?} {:?}", m.poisson[0], m.poisson[1])),
        ("RESTITUTION", pairs(0)),
        ("FRICTION", pairs(1)),
        ("ROLLING_FRICTION", pairs(2)),
        ("ROLLING", rolling.liggghts_keyword().to_string()),
        ("DT_S", format!("{:?}", g.dt_s)),
        ("GRAVITY_M_S2", format!("{:?}", g.gravity_m_s2)),
        ("FIXED_X_M", format!("{:?}", g.fixed_x_m)),
        ("FLOATING_X_M", format!("{:?}", g.floating_x_m)),
        ("PERIOD_S", format!("{:?}", 2.0 * PI / g.spin_rad_s.abs())),
        ("OUTLET_Z_M", format!("{:?}", g.outlet_z_m)),
        ("SAMPLE_STEPS", sample.to_string()),
        ("THERMO_STEPS", (10 * sample).to_string()),
        ("STEPS", steps.to_string()),
    ];
    let mut text = LIGGGHTS_TEMPLATE.to_string();
    for (key, value) in values {
        text = text.replace(&format!("{{{{{key}}}}}"), &value);
    }
    text
}

/// ASCII STL of `triangles` named `name`.
fn stl(name: &str, triangles: &[[DVec3; 3]]) -> String {
    let mut s = format!("solid {name}\n");
    for t in triangles {
        let n = (t[1] - t[0]).cross(t[2] - t[0]).normalize_or_zero();
        let _ = writeln!(
            s,
            " facet normal {:e} {:e} {:e}\n  outer loop",
            n.x, n.y, n.z
        );
        for v in t {
            let _ = writeln!(s, "   vertex {:.12e} {:.12e} {:.12e}", v.x, v.y, v.z);
        }
        s.push_str("  endloop\n endfacet\n");
    }
    let _ = writeln!(s, "endsolid {name}");
    s
}

/// Half-width of the meshes along y: the periodic cell less 1 µm, inside LIGGGHTS' box.
fn mesh_half_y_m(g: &NipGeometry) -> (f64, f64) {
    (g.slice_y_m.0 + 1e-6, g.slice_y_m.1 - 1e-6)
}

/// Elevation of the arcs' lower end at the start, rad: just above the outlet.
fn arc_low_rad(g: &NipGeometry) -> f64 {
    (0.95 * g.outlet_z_m / g.roll_radius_m).asin()
}

/// The arc of the roll whose axis is at `axis_x_m` facing the gap, as triangles: from just above
/// the outlet to 50 mm above the chute's lower edge, and `turn_rad` further up, so that after the
/// mesh has turned by `turn_rad` (its nip side moving down) it still reaches above the chute's edge.
pub fn roll_arc(g: &NipGeometry, axis_x_m: f64, turn_rad: f64) -> Vec<[DVec3; 3]> {
    let r = g.roll_radius_m;
    let toward_gap = -axis_x_m.signum();
    let z_hi = (g.chute_z_m.0 + 0.05).min(0.9 * r);
    let a0 = arc_low_rad(g);
    let a1 = ((z_hi / r).asin() + turn_rad).min(0.49 * PI);
    let n = ((a1 - a0) / FACET_ANGLE_RAD).ceil() as usize;
    let (y0, y1) = mesh_half_y_m(g);
    let point = |k: usize, y: f64| {
        let a = a0 + (a1 - a0) * k as f64 / n as f64;
        DVec3::new(axis_x_m + toward_gap * r * a.cos(), y, r * a.sin())
    };
    (0..n)
        .flat_map(|k| {
            let (p, q, s, t) = (
                point(k, y0),
                point(k + 1, y0),
                point(k + 1, y1),
                point(k, y1),
            );
            [[p, q, s], [p, s, t]]
        })
        .collect()
}

/// Angle each roll turns in a run, rad.
fn turn_rad(g: &NipGeometry, settings: &NipSettings) -> f64 {
    g.spin_rad_s.abs() * settings.duration_s
}

/// The chute's two walls as triangles, in panels about as tall as the slice is wide
/// (LIGGGHTS refuses a mesh of long thin triangles).
pub fn chute_walls(g: &NipGeometry) -> Vec<[DVec3; 3]> {
    let (y0, y1) = mesh_half_y_m(g);
    let (z0, z1) = g.chute_z_m;
    let panels = ((z1 - z0) / g.length_m()).ceil().max(1.0) as usize;
    let z = |k: usize| z0 + (z1 - z0) * k as f64 / panels as f64;
    [-g.chute_half_width_m, g.chute_half_width_m]
        .into_iter()
        .flat_map(|x| {
            (0..panels).flat_map(move |k| {
                let v = |y, z| DVec3::new(x, y, z);
                let (a, b) = (z(k), z(k + 1));
                [
                    [v(y0, a), v(y1, a), v(y1, b)],
                    [v(y0, a), v(y1, b), v(y0, b)],
                ]
            })
        })
        .collect()
}

/// The packing in LIGGGHTS' `read_data` format (atom style granular: id type diameter density
/// x y z), with the box.
///
/// The box holds the turning arcs at every instant: along x their far ends, along z down to the
/// arcs' lower end after `turn_rad`.
pub fn liggghts_data(g: &NipGeometry, m: &NipMaterials, grains: &[Grain], turn_rad: f64) -> String {
    let top = grains
        .iter()
        .map(|p| p.position_m.z)
        .fold(g.chute_z_m.1, f64::max)
        + 0.1;
    let arc_x_m = roll_arc(g, g.floating_x_m, turn_rad)
        .iter()
        .flatten()
        .map(|v| v.x.abs())
        .fold(0.0_f64, f64::max);
    let x_half = (g.chute_half_width_m + 0.1).max(arc_x_m + 0.01);
    let bottom = g.roll_radius_m * (arc_low_rad(g) - turn_rad).sin() - 0.01;
    let mut s = format!(
        "nip peer packing (hpgr bench nip-peer)\n\n{} atoms\n2 atom types\n\n{:?} {:?} xlo xhi\n\
         {:?} {:?} ylo yhi\n{:?} {:?} zlo zhi\n\nAtoms\n\n",
        grains.len(),
        -x_half,
        x_half,
        g.slice_y_m.0,
        g.slice_y_m.1,
        bottom.min(g.outlet_z_m),
        top
    );
    for (k, p) in grains.iter().enumerate() {
        let _ = writeln!(
            s,
            "{} 1 {:?} {:?} {:?} {:?} {:?}",
            k + 1,
            p.diameter_m,
            m.ore_density_kg_m3,
            p.position_m.x,
            p.position_m.y,
            p.position_m.z
        );
    }
    s
}

/// Writes the LIGGGHTS case into `dir` and starts it (one rank); returns the child.
fn start_liggghts(
    dir: &Path,
    prepared: &PreparedCase,
    rolling: Rolling,
    grains: &[Grain],
    settings: &NipSettings,
) -> Result<std::process::Child> {
    let (g, m) = (&prepared.geometry, &prepared.materials);
    let turn = turn_rad(g, settings);
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let files = [
        ("nip.in", liggghts_input(g, m, rolling, settings)),
        ("nip_atoms.data", liggghts_data(g, m, grains, turn)),
        (
            "fixed_roll.stl",
            stl("fixed_roll", &roll_arc(g, g.fixed_x_m, turn)),
        ),
        (
            "floating_roll.stl",
            stl("floating_roll", &roll_arc(g, g.floating_x_m, turn)),
        ),
        ("chute.stl", stl("chute", &chute_walls(g))),
    ];
    for (name, text) in files {
        std::fs::write(dir.join(name), text)?;
    }
    let log = std::fs::File::create(dir.join("liggghts.out"))?;
    Command::new("liggghts")
        .args(["-in", "nip.in", "-log", "log.liggghts"])
        .current_dir(dir)
        .stdout(log.try_clone()?)
        .stderr(log)
        .spawn()
        .context("starting liggghts")
}

/// Reads the rows of a LIGGGHTS `fix ave/time` file (comment lines skipped).
fn ave_time_rows(text: &str) -> Result<Vec<Vec<f64>>> {
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            l.split_whitespace()
                .map(|w| {
                    w.parse::<f64>()
                        .with_context(|| format!("bad number in `{l}`"))
                })
                .collect()
        })
        .collect()
}

/// LIGGGHTS' samples from its output files: forces (12 columns after the step) and masses
/// (total and below the gap), with `initial_kg` the packing's mass.
pub fn liggghts_samples(
    forces: &str,
    masses: &str,
    dt_s: f64,
    initial_kg: f64,
) -> Result<Vec<Sample>> {
    let (f, m) = (ave_time_rows(forces)?, ave_time_rows(masses)?);
    // LIGGGHTS' own mass at step 0 when it wrote one: its 6 printed digits then cancel in the
    // passed mass instead of appearing as a few mg passed at the start.
    let initial_kg = m
        .iter()
        .find(|r| r.first() == Some(&0.0) && r.len() == 3)
        .map_or(initial_kg, |r| r[1]);
    let mut out = Vec::new();
    for fr in &f {
        // The mass file also has a row at step 0, the force file's averages start after it.
        let mr = m
            .iter()
            .find(|mr| mr.first() == fr.first())
            .with_context(|| format!("no LIGGGHTS mass row for the force row {fr:?}"))?;
        if fr.len() != 13 || mr.len() != 3 {
            bail!("LIGGGHTS rows have the wrong length: {fr:?} / {mr:?}");
        }
        out.push(Sample {
            time_s: fr[0] * dt_s,
            separating_force_n: fr[7],
            fixed_torque_nm: fr[5],
            floating_torque_nm: fr[11],
            passed_kg: mr[2] + (initial_kg - mr[1]),
        });
    }
    if out.is_empty() {
        bail!("LIGGGHTS wrote no samples");
    }
    Ok(out)
}

/// Means over a window, per metre of roll.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WindowMeans {
    /// Separating force, kN/m.
    pub force_kn_per_m: f64,
    /// Drive torque of both rolls, kN·m/m.
    pub torque_knm_per_m: f64,
    /// Drive power of both rolls, kW/m.
    pub power_kw_per_m: f64,
    /// Throughput through the gap, t/(h·m).
    pub throughput_t_per_h_m: f64,
}

/// Means of `samples` over the samples that end in (t0, t1], per metre of `length_m`, the
/// throughput from the passed mass at the window's ends; `None` with fewer than two samples.
pub fn window_means(
    samples: &[Sample],
    t0_s: f64,
    t1_s: f64,
    length_m: f64,
    spin_rad_s: f64,
) -> Option<WindowMeans> {
    let eps = 1e-9;
    let inside: Vec<&Sample> = samples
        .iter()
        .filter(|s| s.time_s > t0_s + eps && s.time_s <= t1_s + eps)
        .collect();
    if inside.len() < 2 {
        return None;
    }
    let n = inside.len() as f64;
    let force = inside.iter().map(|s| s.separating_force_n).sum::<f64>() / n;
    let torque = inside.iter().map(|s| s.drive_torque_nm()).sum::<f64>() / n;
    // The passed mass at t0 is the last sample at or before it (zero before the first).
    let start_kg = samples
        .iter()
        .rfind(|s| s.time_s <= t0_s + eps)
        .map_or(0.0, |s| s.passed_kg);
    let end = inside[inside.len() - 1];
    let rate_kg_s = (end.passed_kg - start_kg) / (end.time_s - t0_s);
    Some(WindowMeans {
        force_kn_per_m: force / length_m * 1e-3,
        torque_knm_per_m: torque / length_m * 1e-3,
        power_kw_per_m: torque * spin_rad_s.abs() / length_m * 1e-3,
        throughput_t_per_h_m: rate_kg_s * 3.6 / length_m,
    })
}

/// What one case measured.
pub struct CaseResult {
    /// The case.
    pub case: NipCase,
    /// Particles of the packing.
    pub particles: usize,
    /// hpgr's samples.
    pub hpgr: Vec<Sample>,
    /// LIGGGHTS' samples.
    pub liggghts: Vec<Sample>,
    /// Wall time of hpgr's stepping, s.
    pub hpgr_wall_s: f64,
    /// Wall time of the LIGGGHTS process, s.
    pub liggghts_wall_s: f64,
}

/// Runs one case in both codes at once (LIGGGHTS as a child process, hpgr here), in `dir`.
pub fn run_case(case: NipCase, settings: &NipSettings, dir: &Path) -> Result<CaseResult> {
    let mut prepared = prepare(case)?;
    let grains = packing(&prepared.geometry, &prepared.materials, settings.fill_kg);
    let initial_kg: f64 = grains
        .iter()
        .map(|p| prepared.materials.ore_density_kg_m3 * hpgr_dem::sphere_volume_m3(p.diameter_m))
        .sum();
    let dt_s = prepared.geometry.dt_s;
    let clock = Instant::now();
    let mut child = start_liggghts(dir, &prepared, case.rolling, &grains, settings)?;
    let particles = grains.len();
    let (hpgr, hpgr_wall_s) = run_hpgr(&mut prepared, &grains, settings)?;
    write_series(&dir.join("hpgr_samples.csv"), &hpgr)?;
    let status = child.wait().context("waiting for liggghts")?;
    let liggghts_wall_s = clock.elapsed().as_secs_f64();
    if !status.success() {
        let log = std::fs::read_to_string(dir.join("liggghts.out")).unwrap_or_default();
        let tail: Vec<&str> = log.lines().rev().take(15).collect();
        bail!(
            "liggghts failed ({status}) in {}; last lines:\n{}",
            dir.display(),
            tail.into_iter().rev().collect::<Vec<_>>().join("\n")
        );
    }
    let read = |name: &str| {
        std::fs::read_to_string(dir.join(name))
            .with_context(|| format!("reading {}", dir.join(name).display()))
    };
    let liggghts = liggghts_samples(
        &read("nip_forces.txt")?,
        &read("nip_mass.txt")?,
        dt_s,
        initial_kg,
    )?;
    write_series(&dir.join("liggghts_samples.csv"), &liggghts)?;
    Ok(CaseResult {
        case,
        particles,
        hpgr,
        liggghts,
        hpgr_wall_s,
        liggghts_wall_s,
    })
}

fn write_series(path: &Path, samples: &[Sample]) -> Result<()> {
    let mut s =
        String::from("time_s,separating_force_n,fixed_torque_nm,floating_torque_nm,passed_kg\n");
    for x in samples {
        let _ = writeln!(
            s,
            "{},{},{},{},{}",
            x.time_s, x.separating_force_n, x.fixed_torque_nm, x.floating_torque_nm, x.passed_kg
        );
    }
    std::fs::write(path, s).with_context(|| format!("writing {}", path.display()))
}

fn ratio(a: f64, b: f64) -> f64 {
    a / b
}

/// `hpgr bench nip-peer` from its command line: the settings of `--quick` or the default, each
/// given override (fill kg, duration s, window start s) applied, the cases parsed
/// (`GAP_MM-ROLLING`), then [`run_cli`].
pub fn run_command(
    quick: bool,
    cases: &[String],
    fill_kg: Option<f64>,
    duration_s: Option<f64>,
    window_start_s: Option<f64>,
    out: Option<PathBuf>,
) -> Result<()> {
    let mut settings = if quick {
        NipSettings::QUICK
    } else {
        NipSettings::full(pilot_slice_fill_kg()?)
    };
    settings.fill_kg = fill_kg.unwrap_or(settings.fill_kg);
    settings.duration_s = duration_s.unwrap_or(settings.duration_s);
    settings.window_start_s = window_start_s.unwrap_or(settings.window_start_s);
    let cases = cases
        .iter()
        .map(|c| NipCase::parse(c))
        .collect::<Result<Vec<_>>>()?;
    run_cli(&cases, settings, out)
}

/// `hpgr bench nip-peer`: runs `cases` in both codes, prints each case's bins and window means,
/// then one JSON line with the hpgr/LIGGGHTS ratios. The case files stay in `out` when given.
pub fn run_cli(cases: &[NipCase], settings: NipSettings, out: Option<PathBuf>) -> Result<()> {
    if !(settings.window_start_s >= 0.0 && settings.window_start_s < settings.duration_s) {
        bail!("the window must start in [0, duration)");
    }
    super::liggghts::ensure_installed()?;
    let root = out.clone().unwrap_or_else(|| {
        std::env::temp_dir().join(format!("hpgr-nip-peer-{}", std::process::id()))
    });
    let mut rows = Vec::new();
    for case in cases {
        let dir = root.join(case.name());
        let r = run_case(*case, &settings, &dir)?;
        let g = prepare(*case)?.geometry;
        let (len, spin) = (g.length_m(), g.spin_rad_s);
        eprintln!(
            "case {}: {} particles, hpgr {:.0} s, liggghts {:.0} s (wall)",
            case.name(),
            r.particles,
            r.hpgr_wall_s,
            r.liggghts_wall_s
        );
        eprintln!(
            "  bin (s)        force kN/m (hpgr / LIGGGHTS)   power kW/m        throughput t/(h·m)"
        );
        let mut t = 0.0;
        while t + 0.5 * settings.bin_s < settings.duration_s {
            let b = t + settings.bin_s;
            if let (Some(h), Some(l)) = (
                window_means(&r.hpgr, t, b, len, spin),
                window_means(&r.liggghts, t, b, len, spin),
            ) {
                eprintln!(
                    "  {t:.3}–{b:.3}   {:9.1} / {:9.1}      {:7.1} / {:7.1}   {:7.2} / {:7.2}",
                    h.force_kn_per_m,
                    l.force_kn_per_m,
                    h.power_kw_per_m,
                    l.power_kw_per_m,
                    h.throughput_t_per_h_m,
                    l.throughput_t_per_h_m
                );
            }
            t = b;
        }
        let (t0, t1) = (settings.window_start_s, settings.duration_s);
        let h = window_means(&r.hpgr, t0, t1, len, spin).context("hpgr: window too short")?;
        let l =
            window_means(&r.liggghts, t0, t1, len, spin).context("liggghts: window too short")?;
        println!(
            "{:<10} window {t0:.3}–{t1:.3} s | force kN/m {:9.1} / {:9.1} ({:.3}) | torque \
             kN·m/m {:7.2} / {:7.2} ({:.3}) | power kW/m {:7.1} / {:7.1} | throughput t/(h·m) \
             {:7.2} / {:7.2} ({:.3})",
            case.name(),
            h.force_kn_per_m,
            l.force_kn_per_m,
            ratio(h.force_kn_per_m, l.force_kn_per_m),
            h.torque_knm_per_m,
            l.torque_knm_per_m,
            ratio(h.torque_knm_per_m, l.torque_knm_per_m),
            h.power_kw_per_m,
            l.power_kw_per_m,
            h.throughput_t_per_h_m,
            l.throughput_t_per_h_m,
            ratio(h.throughput_t_per_h_m, l.throughput_t_per_h_m),
        );
        let means = |w: &WindowMeans| {
            json!({
                "force_kn_per_m": w.force_kn_per_m,
                "torque_knm_per_m": w.torque_knm_per_m,
                "power_kw_per_m": w.power_kw_per_m,
                "throughput_t_per_h_m": w.throughput_t_per_h_m,
            })
        };
        rows.push(json!({
            "case": case.name(),
            "gap_mm": case.gap_mm,
            "rolling": case.rolling.scene_value(),
            "particles": r.particles,
            "window_s": [t0, t1],
            "hpgr": means(&h),
            "liggghts": means(&l),
            "force_ratio": ratio(h.force_kn_per_m, l.force_kn_per_m),
            "torque_ratio": ratio(h.torque_knm_per_m, l.torque_knm_per_m),
            "throughput_ratio": ratio(h.throughput_t_per_h_m, l.throughput_t_per_h_m),
            "hpgr_wall_s": r.hpgr_wall_s,
            "liggghts_wall_s": r.liggghts_wall_s,
        }));
    }
    if out.is_none() {
        let _ = std::fs::remove_dir_all(&root);
    }
    println!(
        "{}",
        json!({
            "fill_kg": settings.fill_kg,
            "duration_s": settings.duration_s,
            "bin_s": settings.bin_s,
            "cases": rows,
        })
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn case() -> NipCase {
        NipCase {
            gap_mm: 6.0,
            rolling: Rolling::Cdt,
        }
    }

    #[test]
    fn the_liggghts_input_has_the_scenes_geometry_and_materials() {
        let p = prepare(case()).unwrap();
        let g = &p.geometry;
        // The pilot: D 1000 mm, 24 mm slice, 0.5 m/s, 200 mm chute; the gap of the case.
        assert!((g.roll_radius_m - 0.5).abs() < 1e-12);
        assert!((g.floating_x_m - g.fixed_x_m - 2.0 * 0.5 - 6e-3).abs() < 1e-12);
        assert!((g.length_m() - 0.024).abs() < 1e-12);
        assert!((g.spin_rad_s - 1.0).abs() < 1e-12);
        assert!((g.chute_half_width_m - 0.1).abs() < 1e-12);
        assert!((g.outlet_z_m + OUTLET_DEPTH_MM * 1e-3).abs() < 1e-12);
        let text = liggghts_input(g, &p.materials, Rolling::Cdt, &NipSettings::QUICK);
        assert!(!text.contains("{{"), "a placeholder is left:\n{text}");
        for line in [
            "youngsModulus peratomtype 5000000000.0 210000000000.0",
            "poissonsRatio peratomtype 0.25 0.3",
            "coefficientRestitution peratomtypepair 2 0.2 0.15 0.15 0.5",
            "coefficientFriction peratomtypepair 2 0.55 0.49 0.49 0.3",
            "coefficientRollingFriction peratomtypepair 2 0.102 0.094 0.094 0.0",
            "pair_style gran model hertz tangential history rolling_friction cdt",
            &format!("timestep {:?}", g.dt_s),
            &format!(
                "move/mesh mesh fixed_roll rotate origin {:?} 0.0 0.0 axis 0.0 1.0 0.0 period {:?}",
                g.fixed_x_m,
                2.0 * PI
            ),
            &format!("region outlet block INF INF INF INF INF {:?}", g.outlet_z_m),
            "every 425 \"delete_atoms region outlet\"",
        ] {
            assert!(text.contains(line), "`{line}` missing from:\n{text}");
        }
        let none = liggghts_input(g, &p.materials, Rolling::None, &NipSettings::QUICK);
        assert!(none.contains("tangential history\npair_coeff"));
    }

    #[test]
    fn the_roll_arcs_lie_on_the_rolls_and_the_packing_clear_of_every_wall() {
        let p = prepare(case()).unwrap();
        let g = &p.geometry;
        let turn = 0.2;
        for axis in [g.fixed_x_m, g.floating_x_m] {
            let arc = roll_arc(g, axis, turn);
            assert!(arc.len() > 100);
            // Turned by 0.2 rad, the arc still reaches above the chute's lower edge.
            let top_rad = arc
                .iter()
                .flatten()
                .map(|v| (v.z / g.roll_radius_m).asin())
                .fold(f64::NEG_INFINITY, f64::max);
            assert!(g.roll_radius_m * (top_rad - turn).sin() > g.chute_z_m.0);
            for v in arc.iter().flatten() {
                let r = (v.x - axis).hypot(v.z);
                assert!(
                    (r - g.roll_radius_m).abs() < 1e-9,
                    "vertex off the roll: {v}"
                );
                // The facing half, and inside LIGGGHTS' box along y.
                assert!((v.x - axis) * axis < 0.0);
                assert!(v.y > g.slice_y_m.0 && v.y < g.slice_y_m.1);
            }
        }
        let grains = packing(g, &p.materials, 1.0);
        let mass: f64 = grains
            .iter()
            .map(|q| p.materials.ore_density_kg_m3 * hpgr_dem::sphere_volume_m3(q.diameter_m))
            .sum();
        assert!((1.0..1.1).contains(&mass), "packing of {mass} kg");
        for q in &grains {
            let r = 0.5 * q.diameter_m;
            let x = q.position_m;
            assert!(x.z > r && x.x.abs() + r < g.chute_half_width_m);
            for axis in [g.fixed_x_m, g.floating_x_m] {
                assert!((x.x - axis).hypot(x.z) > g.roll_radius_m + r);
            }
        }
    }

    #[test]
    fn window_means_are_per_metre_and_the_throughput_is_the_passed_mass_rate() {
        let samples: Vec<Sample> = (1..=10)
            .map(|k| Sample {
                time_s: 0.01 * k as f64,
                separating_force_n: 240.0,
                fixed_torque_nm: -12.0,
                floating_torque_nm: 12.0,
                passed_kg: 0.001 * k as f64,
            })
            .collect();
        let w = window_means(&samples, 0.05, 0.1, 0.024, 1.0).unwrap();
        assert!((w.force_kn_per_m - 10.0).abs() < 1e-12);
        assert!((w.torque_knm_per_m - 1.0).abs() < 1e-12);
        assert!((w.power_kw_per_m - 1.0).abs() < 1e-12);
        // 0.1 kg/s over 0.024 m: 15 t/(h·m).
        assert!((w.throughput_t_per_h_m - 15.0).abs() < 1e-9);
    }

    #[test]
    fn liggghts_rows_become_samples() {
        let forces = "# Time-averaged data\n# TimeStep a b\n100 1 2 3 4 -5 6 7 8 9 10 11 12\n";
        let masses =
            "# Time-averaged data\n# TimeStep v_m_all v_m_under\n0 1.0 0.0\n100 0.9 0.05\n";
        let s = liggghts_samples(forces, masses, 1e-5, 1.0).unwrap();
        assert_eq!(s.len(), 1);
        assert!((s[0].time_s - 1e-3).abs() < 1e-15);
        assert_eq!(s[0].separating_force_n, 7.0);
        assert_eq!(s[0].fixed_torque_nm, -5.0);
        assert_eq!(s[0].floating_torque_nm, 11.0);
        assert!((s[0].passed_kg - 0.15).abs() < 1e-12);
    }
}
