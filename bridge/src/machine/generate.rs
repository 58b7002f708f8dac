//! From a `[machine]` section to the scene's primitives: the two roll bodies and their walls
//! (studs, wear), the confinement, the hopper, the feed factory, the discharge outlets that are
//! the throughput sensors, the floating roll and its cylinders; and the [`MachineLayout`] the
//! sensors need. The generated scene is an ordinary scene: `hpgr check` and `/scene` show it.
//!
//! Machine frame (docs/physics.md §1): x across the rolls (the floating roll at +x), y along the
//! axes, z up; the gap at the origin, the roll centres at z = 0. The drive side is at y < 0.
//! `--quick` makes a periodic slice of the roll centre: y is periodic over the slice width, there
//! is no confinement, and the masses, forces and feed scale with the slice's share of L.

use std::f64::consts::PI;

use super::schema::{
    ConfinementEntry, ConfinementKind, FeedControl, FeedSizeEntry, FlangeRoll, MachineEntry,
    SpinKind, WearProfileKind, WornRolls,
};
use crate::scene::schema::{
    AxisEntry, BodyEntry, BoxEntry, ConstantForceEntry, FacingEntry, FactoryEntry, FlangeEntry,
    FlangeStudsEntry, FloatingRollEntry, FractionsByEntry, HingeEntry, HydraulicsEntry, MeshEntry,
    OutletEntry, PeriodicEntry, PolygonEntry, RegionAccelerationEntry, RegionEntry, RollEntry,
    SceneFile, SizeClassEntry, SpinEntry, StudsEntry, WallEntry,
};

/// Body of the fixed roll.
pub const FIXED_ROLL: &str = "fixed_roll";
/// Body of the floating roll.
pub const FLOATING_ROLL: &str = "floating_roll";
/// Bodies of the spring-loaded cheek plates (DS, NDS).
pub const CHEEK_PLATE_BODIES: [&str; 2] = ["cheek_plate_ds", "cheek_plate_nds"];
/// The feed factory.
pub const FEED: &str = "feed";
/// The drive-side half of a segregated feed.
pub const FEED_DS: &str = "feed_ds";
/// The non-drive-side half of a segregated feed.
pub const FEED_NDS: &str = "feed_nds";
/// The outlet under the rolls' width: the "rolls" throughput sensor.
pub const OUTLET_ROLLS: &str = "sensor_rolls";
/// The outlets beside it, to 1.25 L (wider on a short roll): with the rolls' one, the "total"
/// sensor.
pub const OUTLETS_BYPASS: [&str; 2] = ["sensor_bypass_ds", "sensor_bypass_nds"];
/// The outlet under everything else (what falls wider than the sensors).
pub const OUTLET_SPILL: &str = "spill";

/// Height of an axial profile bin (docs/physics.md §7), m.
pub const PROFILE_BIN_HEIGHT_M: f64 = 0.1;

/// End-stop stiffness of a full-length machine's floating roll, N/m.
pub const STOP_STIFFNESS_N_PER_M: f64 = 1e11;
/// End-stop damping of a full-length machine's floating roll, N·s/m.
pub const STOP_DAMPING_N_S_PER_M: f64 = 3e7;

/// Points of a worn roll's radius profile along its length.
const WEAR_PROFILE_POINTS: usize = 33;

/// What the sensors and the summary need to know of a generated machine (SI).
#[derive(Clone, Debug, PartialEq)]
pub struct MachineLayout {
    /// Roll diameter to the stud tips, m.
    pub diameter_m: f64,
    /// Roll length simulated (the slice width in a periodic slice), m.
    pub length_m: f64,
    /// Peripheral speed of the fixed roll, m/s.
    pub speed_m_per_s: f64,
    /// Whether this is a periodic slice.
    pub periodic_slice: bool,
    /// The machine's roll length L, m (`length_m` unless this is a periodic slice).
    pub machine_length_m: f64,
    /// Gap at the floating roll's scene position, m.
    pub initial_gap_m: f64,
    /// The profile bins: start along y, width, count.
    pub bins_start_m: f64,
    /// Width of a profile bin, m.
    pub bin_width_m: f64,
    /// Number of profile bins.
    pub bins: usize,
    /// The hopper and nip above the gap whose content choke feeding keeps: (min, max) corners, m.
    pub hopper_box_m: ([f64; 3], [f64; 3]),
    /// Sensor sample interval, s.
    pub sample_interval_s: f64,
    /// Steady window start set by the scene, s.
    pub steady_start_s: Option<f64>,
    /// Steady-window detection tolerance.
    pub steady_tolerance: f64,
    /// When the floating roll is released, s.
    pub release_s: f64,
}

/// Settings of a generation: full length, or the periodic slice of `--quick`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Generation {
    /// The periodic slice of `[machine.quick]`.
    pub quick: bool,
}

/// Most axial profile bins a machine's sensors may have (`machine.sensors.bin_width_mm`): 10⁴,
/// a tenth of a millimetre over a 1 m roll, far finer than any particle; each bin's channels
/// are recorded at every sensor sample.
pub const MAX_PROFILE_BINS: usize = 10_000;

/// A problem with a machine section: the key (below `machine`) and what is wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct MachineError {
    /// Key path, e.g. `machine.rolls.diameter_mm`.
    pub key: String,
    /// What is wrong.
    pub message: String,
}

fn err<T>(key: &str, message: impl Into<String>) -> Result<T, MachineError> {
    Err(MachineError {
        key: format!("machine.{key}"),
        message: message.into(),
    })
}

fn positive(key: &str, value: f64) -> Result<f64, MachineError> {
    if value > 0.0 && value.is_finite() {
        Ok(value)
    } else {
        err(key, format!("must be positive, got {value}"))
    }
}

fn non_negative(key: &str, value: f64) -> Result<f64, MachineError> {
    if value >= 0.0 && value.is_finite() {
        Ok(value)
    } else {
        err(key, format!("must be ≥ 0, got {value}"))
    }
}

/// Grid spacing of a grooved cheek plate across the groove's band (along x), m.
const GROOVE_FINE_DX_M: f64 = 2e-3;
/// Grid spacing of a grooved cheek plate over the groove's height (along z), m.
const GROOVE_FINE_DZ_M: f64 = 5e-3;
/// Grid spacing of a grooved cheek plate away from the groove, m.
const GROOVE_COARSE_M: f64 = 25e-3;

/// A worn groove in a cheek plate (SI), from `machine.confinement.cheek_plate_groove`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CheekGroove {
    /// Depth at the gap level z = 0 and below it, m.
    pub depth_m: f64,
    /// Height above the gap where the depth has fallen linearly to 0, m.
    pub height_m: f64,
    /// Roll radius to the stud tips R, m.
    pub roll_radius_m: f64,
    /// Initial gap g0 between the roll envelopes, m.
    pub gap_m: f64,
}

impl CheekGroove {
    /// Half-width of the groove's band at height `z_m` (m): the rolls' envelope circles as
    /// seen on the plate, g0/2 + R − √(R² − z²), m (R beyond |z| ≥ R).
    pub fn half_width_m(&self, z_m: f64) -> f64 {
        let r = self.roll_radius_m;
        let z = z_m.abs().min(r);
        0.5 * self.gap_m + r - (r * r - z * z).sqrt()
    }

    /// Depth of the groove at `x_m`, `z_m` (m) as the grid samples it, m: the depth at z (the
    /// full depth at and below the gap, linear to 0 at the height) inside the band, 0 outside.
    pub fn depth_at_m(&self, x_m: f64, z_m: f64) -> f64 {
        if z_m >= self.height_m || x_m.abs() > self.half_width_m(z_m) {
            0.0
        } else {
            self.depth_m * (1.0 - z_m.max(0.0) / self.height_m)
        }
    }
}

/// The groove of `c`, checked, for rolls of radius `roll_radius_m` and initial gap `gap_m`
/// (m); none without one.
fn cheek_plate_groove(
    c: &ConfinementEntry,
    roll_radius_m: f64,
    gap_m: f64,
) -> Result<Option<CheekGroove>, MachineError> {
    let Some(g) = &c.cheek_plate_groove else {
        return Ok(None);
    };
    if c.kind != ConfinementKind::CheekPlates {
        return err(
            "confinement.cheek_plate_groove",
            "a groove needs cheek plates: set `kind = \"cheek_plates\"`",
        );
    }
    let depth_m = positive("confinement.cheek_plate_groove.depth_mm", g.depth_mm)? * 1e-3;
    let height_m = positive("confinement.cheek_plate_groove.height_mm", g.height_mm)? * 1e-3;
    if height_m >= roll_radius_m {
        return err(
            "confinement.cheek_plate_groove.height_mm",
            format!(
                "must be below the roll radius {} mm, got {}",
                roll_radius_m * 1e3,
                g.height_mm
            ),
        );
    }
    Ok(Some(CheekGroove {
        depth_m,
        height_m,
        roll_radius_m,
        gap_m,
    }))
}

/// Grid lines from `lo` to `hi` (m, lo < hi) in `n` = ⌈(hi − lo) / `step`⌉ equal cells.
fn grid_lines(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    let n = ((hi - lo) / step).ceil().max(1.0) as usize;
    (0..=n)
        .map(|i| {
            if i == n {
                hi
            } else {
                lo + (hi - lo) * i as f64 / n as f64
            }
        })
        .collect()
}

/// Joins grid line runs that share their end points into one increasing list.
fn join_lines(runs: &[Vec<f64>]) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::new();
    for run in runs {
        for &v in run {
            if out.last().is_none_or(|&last| v > last) {
                out.push(v);
            }
        }
    }
    out
}

/// A cheek plate (or a hopper end wall) in the plane y = `y_m` over x ∈ [−`x_half_m`,
/// `x_half_m`], z ∈ [`z_low_m`, `z_top_m`] (m), on `base`'s name, body and material: a polygon,
/// or with a `groove` an inline triangle mesh, a height field over the plate's x–z rectangle
/// whose face is set back (towards larger |y|) by the groove's depth
/// ([`CheekGroove::depth_at_m`] at the grid nodes; the groove's side walls slope over one fine
/// cell). The grid is fine (≤ 2 mm along x) over the groove's band and (≤ 5 mm along z) from the
/// plate's bottom to the groove's height, with grid lines on the gap level and at the height;
/// coarse (≤ 25 mm) elsewhere.
pub fn cheek_plate_wall(
    base: WallEntry,
    y_m: f64,
    x_half_m: f64,
    z_low_m: f64,
    z_top_m: f64,
    groove: Option<&CheekGroove>,
) -> WallEntry {
    let Some(g) = groove else {
        return WallEntry {
            polygon: Some(PolygonEntry {
                vertices_m: vec![
                    [-x_half_m, y_m, z_low_m],
                    [x_half_m, y_m, z_low_m],
                    [x_half_m, y_m, z_top_m],
                    [-x_half_m, y_m, z_top_m],
                ],
            }),
            ..base
        };
    };
    // Along x: fine, symmetric about x = 0 with a node there, over the widest band the groove
    // has on the plate plus one cell for its side walls.
    let z_groove_hi_m = g.height_m.min(z_top_m);
    let widest_m = g.half_width_m(z_groove_hi_m).max(g.half_width_m(z_low_m));
    let m = ((widest_m + GROOVE_FINE_DX_M) / GROOVE_FINE_DX_M).ceil();
    let fine_x_m = (m * GROOVE_FINE_DX_M).min(x_half_m);
    let fine: Vec<f64> = (0..=m as usize).map(|i| fine_x_m * i as f64 / m).collect();
    let mut xs: Vec<f64> = fine.iter().rev().map(|x| -x).collect();
    xs.extend_from_slice(&fine[1..]);
    if fine_x_m < x_half_m {
        let left = grid_lines(-x_half_m, -fine_x_m, GROOVE_COARSE_M);
        let right = grid_lines(fine_x_m, x_half_m, GROOVE_COARSE_M);
        xs = join_lines(&[left, xs, right]);
    }
    // Along z: fine from the bottom to the gap and on to the groove's height, coarse above.
    let mut runs = Vec::new();
    if z_low_m < 0.0 {
        runs.push(grid_lines(z_low_m, 0.0_f64.min(z_top_m), GROOVE_FINE_DZ_M));
    }
    let z_fine_lo_m = z_low_m.max(0.0);
    if z_groove_hi_m > z_fine_lo_m {
        runs.push(grid_lines(z_fine_lo_m, z_groove_hi_m, GROOVE_FINE_DZ_M));
    }
    let z_coarse_lo_m = z_low_m.max(z_groove_hi_m);
    if z_top_m > z_coarse_lo_m {
        runs.push(grid_lines(z_coarse_lo_m, z_top_m, GROOVE_COARSE_M));
    }
    let zs = join_lines(&runs);
    // Set back away from the roll ends: towards −y on the drive side, +y on the other.
    let outward = if y_m < 0.0 { -1.0 } else { 1.0 };
    let node = |x: f64, z: f64| [x, y_m + outward * g.depth_at_m(x, z), z];
    let mut triangles = Vec::with_capacity(2 * (xs.len() - 1) * (zs.len() - 1));
    for zw in zs.windows(2) {
        for xw in xs.windows(2) {
            let (a, b) = (node(xw[0], zw[0]), node(xw[1], zw[0]));
            let (c, d) = (node(xw[1], zw[1]), node(xw[0], zw[1]));
            triangles.push([a, b, c]);
            triangles.push([a, c, d]);
        }
    }
    WallEntry {
        mesh: Some(MeshEntry {
            file: None,
            triangles_m: Some(triangles),
            scale: 1.0,
            offset_m: [0.0; 3],
        }),
        ..base
    }
}

/// The size classes of `entries` (key `key`) in metres, and the largest diameter, m.
fn size_classes(
    key: &str,
    entries: &[FeedSizeEntry],
) -> Result<(Vec<SizeClassEntry>, f64), MachineError> {
    if entries.is_empty() {
        return err(key, "give at least one size class");
    }
    let mut d_max_m: f64 = 0.0;
    let mut classes = Vec::with_capacity(entries.len());
    for (k, s) in entries.iter().enumerate() {
        let d = positive(&format!("{key}[{k}].diameter_mm"), s.diameter_mm)? * 1e-3;
        positive(&format!("{key}[{k}].fraction"), s.fraction)?;
        d_max_m = d_max_m.max(d);
        classes.push(SizeClassEntry {
            diameter_m: d,
            fraction: s.fraction,
        });
    }
    Ok((classes, d_max_m))
}

/// Expands `file`'s `[machine]` into primitives: returns the scene without the machine section
/// and with the generated bodies, walls, factory, outlets, floating roll and (unless given)
/// hydraulics appended, and the layout. Generated names must not clash with the scene's own.
pub fn expand(
    file: &SceneFile,
    machine: &MachineEntry,
    generation: Generation,
) -> Result<(SceneFile, MachineLayout), MachineError> {
    let m = machine;
    let r = &m.rolls;
    let mm = 1e-3;
    let diameter_m = positive("rolls.diameter_mm", r.diameter_mm)? * mm;
    let full_length_m = positive("rolls.length_mm", r.length_mm)? * mm;
    let speed = positive("rolls.speed_m_per_s", r.speed_m_per_s)?;
    let zero_gap_m = non_negative("rolls.zero_gap_mm", r.zero_gap_mm)? * mm;
    let gap0_m = positive("rolls.initial_gap_mm", r.initial_gap_mm)? * mm;
    if gap0_m < zero_gap_m {
        return err(
            "rolls.initial_gap_mm",
            format!(
                "the initial gap {} mm is below the zero gap {} mm",
                r.initial_gap_mm, r.zero_gap_mm
            ),
        );
    }
    let radius_m = 0.5 * diameter_m;
    let stud_height_m = match &r.studs {
        Some(s) => {
            positive("rolls.studs.height_mm", s.height_mm)?;
            positive("rolls.studs.diameter_mm", s.diameter_mm)?;
            let a = s.autogenous_area_fraction;
            if !(1.0 - PI / 4.0..1.0).contains(&a) {
                return err(
                    "rolls.studs.autogenous_area_fraction",
                    format!("must be in [1 − π/4, 1) = [0.215, 1), got {a}"),
                );
            }
            s.height_mm * mm
        }
        None => 0.0,
    };
    let base_radius_m = radius_m - stud_height_m;
    if base_radius_m <= 0.0 {
        return err(
            "rolls.studs.height_mm",
            "the studs are taller than the roll radius",
        );
    }
    let spin = speed / radius_m;
    let x_centre = radius_m + 0.5 * gap0_m;

    // The simulated length: the whole roll, or the slice.
    let slice_m = if generation.quick {
        Some(positive("quick.slice_width_mm", m.quick.slice_width_mm)? * mm)
    } else {
        None
    };
    let length_m = slice_m.unwrap_or(full_length_m);
    let share = length_m / full_length_m;

    // Feed.
    let (sizes, d_max_m) = size_classes("feed.sizes", &m.feed.sizes)?;
    let d_max_m = match &m.feed.sizes_nds {
        Some(nds) => d_max_m.max(size_classes("feed.sizes_nds", nds)?.1),
        None => d_max_m,
    };
    // The roll walls of a slice reach past the periodic cell by this much.
    let overhang_m = 2.0 * d_max_m;

    let c = &m.confinement;
    let clearance_m = non_negative("confinement.bypass_clearance_mm", c.bypass_clearance_mm)? * mm;
    let flange_height_m = positive("confinement.flange_height_mm", c.flange_height_mm)? * mm;
    let flanges = c.kind == ConfinementKind::Flanges && slice_m.is_none();
    let groove = cheek_plate_groove(c, radius_m, gap0_m)?;
    // Half-width of the "total" sensor and the profiles: 1.25 L, and at least the clearance and
    // two feed diameters beyond each roll end, so that a short roll's bypass is not spilled.
    let total_half_m =
        0.5 * full_length_m + (0.125 * full_length_m).max(clearance_m + 2.0 * d_max_m);
    // Flange studs: the rolls' studs, on the band from the roll's envelope to the rim.
    let flange_studs = if c.flange_studs {
        if c.kind != ConfinementKind::Flanges {
            return err(
                "confinement.flange_studs",
                "studs need flanges: set `kind = \"flanges\"`",
            );
        }
        let Some(s) = &r.studs else {
            return err(
                "confinement.flange_studs",
                "the flanges take the rolls' studs: give `machine.rolls.studs`",
            );
        };
        Some(FlangeStudsEntry {
            diameter_m: s.diameter_mm * mm,
            height_m: s.height_mm * mm,
            covered_fraction: 1.0 - s.autogenous_area_fraction,
            inner_radius_m: radius_m,
            facing: FacingEntry::PlusY,
        })
    } else {
        None
    };
    // Half-width between the side walls (cheek plates, or the flanges' planes).
    let side_y = match (slice_m, c.kind) {
        (Some(w), _) => 0.5 * w + overhang_m,
        (None, ConfinementKind::CheekPlates) => 0.5 * full_length_m + clearance_m,
        (None, ConfinementKind::Flanges) => 0.5 * full_length_m,
    };
    // Roll extents along y, per roll (fixed, floating).
    let roll_half = |floating: bool| -> f64 {
        match slice_m {
            Some(w) => 0.5 * w + overhang_m,
            None => {
                let carries_flanges =
                    flanges && (c.flange_roll == FlangeRoll::Floating) == floating;
                if flanges && !carries_flanges {
                    0.5 * full_length_m - clearance_m
                } else {
                    0.5 * full_length_m
                }
            }
        }
    };

    // Wear: depth w(y) off the base radius.
    let wear_at = |y: f64| -> Result<f64, MachineError> {
        let Some(w) = &r.wear else { return Ok(0.0) };
        let half = 0.5 * full_length_m;
        let depth = || -> Result<f64, MachineError> {
            match w.depth_mm {
                Some(d) => Ok(non_negative("rolls.wear.depth_mm", d)? * mm),
                None => err("rolls.wear.depth_mm", "required for this profile"),
            }
        };
        let u = (y.abs() / half).min(1.0);
        Ok(match w.profile {
            WearProfileKind::Parabolic => depth()? * (1.0 - u * u),
            WearProfileKind::Trapezoidal => {
                let f = w.flat_fraction;
                if !(0.0..1.0).contains(&f) {
                    return err(
                        "rolls.wear.flat_fraction",
                        format!("must be in [0, 1), got {f}"),
                    );
                }
                depth()? * if u <= f { 1.0 } else { (1.0 - u) / (1.0 - f) }
            }
            WearProfileKind::Table => {
                let Some(t) = &w.table_mm else {
                    return err("rolls.wear.table_mm", "required with profile = \"table\"");
                };
                if t.len() < 2 || t.windows(2).any(|p| p[1][0] <= p[0][0]) {
                    return err(
                        "rolls.wear.table_mm",
                        "give at least 2 points [y_mm, wear_mm] with y increasing",
                    );
                }
                let y_mm = (y / mm).clamp(t[0][0], t[t.len() - 1][0]);
                let k = t.partition_point(|p| p[0] <= y_mm).clamp(1, t.len() - 1);
                let (a, b) = (t[k - 1], t[k]);
                mm * (a[1] + (b[1] - a[1]) * (y_mm - a[0]) / (b[0] - a[0]))
            }
        })
    };
    let worn = |floating: bool| match &r.wear {
        None => false,
        Some(w) => match w.rolls {
            WornRolls::Both => true,
            WornRolls::Fixed => !floating,
            WornRolls::Floating => floating,
        },
    };
    let roll_wall = |floating: bool| -> Result<RollEntry, MachineError> {
        let half = roll_half(floating);
        let profile = if worn(floating) {
            let mut points = Vec::with_capacity(WEAR_PROFILE_POINTS);
            for k in 0..WEAR_PROFILE_POINTS {
                let y = -half + 2.0 * half * k as f64 / (WEAR_PROFILE_POINTS - 1) as f64;
                let rr = base_radius_m - wear_at(y)?;
                if rr <= 0.0 {
                    return err("rolls.wear", "the wear is deeper than the roll radius");
                }
                points.push([y, rr]);
            }
            Some(points)
        } else {
            None
        };
        Ok(RollEntry {
            radius_m: profile.is_none().then_some(base_radius_m),
            y_min_m: profile.is_none().then_some(-half),
            y_max_m: profile.is_none().then_some(half),
            profile_m: profile,
            studs: r.studs.as_ref().map(|s| StudsEntry {
                diameter_m: s.diameter_mm * mm,
                height_m: s.height_mm * mm,
                area_fraction: Some(1.0 - s.autogenous_area_fraction),
                lattice: None,
            }),
        })
    };

    let mut out = file.clone();
    out.machine = None;
    let floating_spin = match r.floating_spin {
        SpinKind::Driven => SpinEntry::Driven,
        SpinKind::Free => SpinEntry::Free,
    };
    out.bodies.push(BodyEntry {
        name: FIXED_ROLL.into(),
        position_m: [-x_centre, 0.0, 0.0],
        rotation_vector_rad: None,
        axis: None,
        angle_deg: None,
        velocity_m_per_s: [0.0; 3],
        angular_velocity_rad_per_s: [0.0, spin, 0.0],
    });
    out.bodies.push(BodyEntry {
        name: FLOATING_ROLL.into(),
        position_m: [x_centre, 0.0, 0.0],
        rotation_vector_rad: None,
        axis: None,
        angle_deg: None,
        velocity_m_per_s: [0.0; 3],
        // A free roll starts at the speed it would be driven at.
        angular_velocity_rad_per_s: [0.0, -spin, 0.0],
    });
    let material = r.material.clone();
    let wall = |name: &str, body: &str| WallEntry {
        name: name.into(),
        body: body.into(),
        material: material.clone(),
        plane: None,
        polygon: None,
        roll: None,
        flange: None,
        mesh: None,
    };
    out.walls.push(WallEntry {
        roll: Some(roll_wall(false)?),
        ..wall(FIXED_ROLL, FIXED_ROLL)
    });
    out.walls.push(WallEntry {
        roll: Some(roll_wall(true)?),
        ..wall(FLOATING_ROLL, FLOATING_ROLL)
    });

    // The hopper: a chute of width W whose lower edges stand `clearance` above the roll tips.
    let h = &m.hopper;
    let width_m = positive("hopper.width_mm", h.width_mm)? * mm;
    let hopper_clearance_m =
        non_negative("hopper.clearance_to_rolls_mm", h.clearance_to_rolls_mm)? * mm;
    let fill_kg = positive("hopper.fill_mass_kg", h.fill_mass_kg)? * share;
    let bulk = positive("hopper.bulk_density_kg_per_m3", h.bulk_density_kg_per_m3)?;
    let reach = x_centre - 0.5 * width_m;
    if !(reach > 0.0 && reach < radius_m) {
        return err(
            "hopper.width_mm",
            format!(
                "the chute must be narrower than the rolls' span ({} mm) and wider than the gap",
                2.0 * x_centre / mm
            ),
        );
    }
    let z_bottom = (radius_m * radius_m - reach * reach).sqrt() + hopper_clearance_m;
    // Length of the column along y: the slice, or between the side walls.
    let y_extent = if slice_m.is_some() {
        length_m
    } else {
        2.0 * side_y
    };
    // Volume between the roll tips from the gap to the chute: ∫ (g0 + 2(R − √(R² − z²))) dz.
    let nip_area = {
        let n = 200;
        (0..n)
            .map(|k| {
                let z = z_bottom * (k as f64 + 0.5) / n as f64;
                gap0_m + 2.0 * (radius_m - (radius_m * radius_m - z * z).sqrt())
            })
            .sum::<f64>()
            * z_bottom
            / n as f64
    };
    let chute_volume = (fill_kg / bulk - nip_area * y_extent).max(0.0);
    // Head room above the fill for the insertions.
    let headroom_m = 0.1;
    let column_m = chute_volume / (width_m * y_extent);
    // A column taller than this many roll diameters is a mistyped fill, not a hopper (its
    // walls would fail later under a generated wall's name).
    const MAX_COLUMN_OF_DIAMETER: f64 = 20.0;
    if column_m > MAX_COLUMN_OF_DIAMETER * 2.0 * radius_m {
        return err(
            "hopper.fill_mass_kg",
            format!(
                "{} kg would stand {column_m:.3e} m high in the chute, more than \
                 {MAX_COLUMN_OF_DIAMETER} roll diameters",
                h.fill_mass_kg
            ),
        );
    }
    let z_top = z_bottom + column_m + headroom_m;
    let chute_wall = |name: &str, x: f64| WallEntry {
        polygon: Some(PolygonEntry {
            vertices_m: vec![
                [x, -side_y, z_bottom],
                [x, side_y, z_bottom],
                [x, side_y, z_top],
                [x, -side_y, z_top],
            ],
        }),
        ..wall(name, crate::scene::FRAME_BODY)
    };
    out.walls
        .push(chute_wall("hopper_fixed_side", -0.5 * width_m));
    out.walls
        .push(chute_wall("hopper_floating_side", 0.5 * width_m));

    // Confinement at the roll ends (none in a periodic slice).
    if slice_m.is_none() {
        let (z_low, label) = match c.kind {
            ConfinementKind::CheekPlates => (
                -non_negative(
                    "confinement.cheek_plate_below_gap_mm",
                    c.cheek_plate_below_gap_mm,
                )? * mm,
                "cheek_plate",
            ),
            // Above the flanges' rims only the chute's end walls confine.
            ConfinementKind::Flanges => (0.5 * z_bottom, "hopper_end"),
        };
        let x_half = x_centre + radius_m;
        // A cheek plate's wall over z_lo..z_hi at y, in the frame of `body` whose origin is
        // `origin` (the frame's: the origin).
        let side_wall = |name: String, body: &str, origin: [f64; 3], y: f64, z_lo: f64, z_hi| {
            let mut w = cheek_plate_wall(wall(&name, body), y, x_half, z_lo, z_hi, groove.as_ref());
            let shift = |v: &mut [f64; 3]| (0..3).for_each(|k| v[k] -= origin[k]);
            if let Some(p) = &mut w.polygon {
                p.vertices_m.iter_mut().for_each(shift);
            }
            if let Some(t) = w.mesh.as_mut().and_then(|m| m.triangles_m.as_mut()) {
                t.iter_mut().flatten().for_each(shift);
            }
            w
        };
        // Spring-loaded plates: the hinge height and the hinge (its axis set per side), checked
        // once.
        let spring = match (&c.cheek_plate_spring, c.kind) {
            (Some(_), ConfinementKind::Flanges) => {
                return err(
                    "confinement.cheek_plate_spring",
                    "spring-loaded cheek plates need kind = \"cheek_plates\"",
                )
            }
            (None, _) => None,
            (Some(sp), _) => {
                let key = |field: &str| format!("confinement.cheek_plate_spring.{field}");
                let z_hinge = positive(&key("hinge_above_gap_mm"), sp.hinge_above_gap_mm)? * mm;
                if z_hinge >= z_top {
                    return err(
                        &key("hinge_above_gap_mm"),
                        format!(
                            "the hinge must be below the chute's top, {:.0} mm above the gap",
                            z_top / mm
                        ),
                    );
                }
                let plate_height_m = z_hinge - z_low;
                let max_opening_m = positive(&key("max_opening_mm"), sp.max_opening_mm)? * mm;
                let plate_mass_kg = positive(&key("plate_mass_kg"), sp.plate_mass_kg)?;
                let hinge = HingeEntry {
                    body: String::new(),
                    axis: [0.0; 3],
                    inertia_kg_m2: plate_mass_kg * plate_height_m * plate_height_m / 3.0,
                    preload_torque_n_m: non_negative(
                        &key("preload_torque_n_m"),
                        sp.preload_torque_n_m,
                    )?,
                    stiffness_n_m_per_rad: non_negative(
                        &key("stiffness_n_m_per_rad"),
                        sp.stiffness_n_m_per_rad,
                    )?,
                    damping_n_m_s_per_rad: non_negative(
                        &key("damping_n_m_s_per_rad"),
                        sp.damping_n_m_s_per_rad,
                    )?,
                    min_angle_deg: 0.0,
                    max_angle_deg: (max_opening_m / z_hinge).atan().to_degrees(),
                };
                Some((z_hinge, hinge))
            }
        };
        for ((side, y), body) in [("ds", -side_y), ("nds", side_y)]
            .into_iter()
            .zip(CHEEK_PLATE_BODIES)
        {
            let fixed_wall = |name: String, z_lo, z_hi| {
                side_wall(name, crate::scene::FRAME_BODY, [0.0; 3], y, z_lo, z_hi)
            };
            let Some((z_hinge, hinge)) = &spring else {
                out.walls
                    .push(fixed_wall(format!("{label}_{side}"), z_low, z_top));
                continue;
            };
            let origin = [0.0, y, *z_hinge];
            out.bodies.push(BodyEntry {
                name: body.into(),
                position_m: origin,
                rotation_vector_rad: None,
                axis: None,
                angle_deg: None,
                velocity_m_per_s: [0.0; 3],
                angular_velocity_rad_per_s: [0.0; 3],
            });
            out.walls
                .push(side_wall(body.into(), body, origin, y, z_low, *z_hinge));
            out.walls
                .push(fixed_wall(format!("hopper_end_{side}"), *z_hinge, z_top));
            out.hinges.push(HingeEntry {
                body: body.into(),
                // Opening (positive) swings the plate's foot away from the roll end: −y on the
                // DS, +y on the NDS.
                axis: [y.signum(), 0.0, 0.0],
                ..hinge.clone()
            });
        }
        if flanges {
            let body = match c.flange_roll {
                FlangeRoll::Fixed => FIXED_ROLL,
                FlangeRoll::Floating => FLOATING_ROLL,
            };
            // Studs face the rolls: the drive side's (y < 0) towards +y, the other's towards −y.
            let sides = [
                ("ds", -0.5 * full_length_m, FacingEntry::PlusY),
                ("nds", 0.5 * full_length_m, FacingEntry::MinusY),
            ];
            for (side, y, facing) in sides {
                out.walls.push(WallEntry {
                    flange: Some(FlangeEntry {
                        y_m: y,
                        inner_radius_m: 0.0,
                        outer_radius_m: radius_m + flange_height_m,
                        studs: flange_studs.as_ref().map(|s| FlangeStudsEntry {
                            facing,
                            ..s.clone()
                        }),
                    }),
                    ..wall(&format!("flange_{side}"), body)
                });
            }
        }
    }

    // The feed: inserted in the chute, kept at the fill mass or at a rate.
    let margin = 0.5 * d_max_m + 1e-4;
    let y_feed = if slice_m.is_some() {
        // The whole periodic cell (the solver shows the factory the particles' images).
        0.5 * length_m
    } else {
        side_y - margin
    };
    let hopper_box_m = (
        [-0.5 * width_m, -side_y, 0.0],
        [0.5 * width_m, side_y, z_top],
    );
    let (mass_rate, keep) = match m.feed.control {
        FeedControl::Level => (None, Some(fill_kg)),
        FeedControl::Rate => match m.feed.rate_t_per_h {
            Some(t_per_h) => (
                Some(positive("feed.rate_t_per_h", t_per_h)? / 3.6 * share),
                None,
            ),
            None => return err("feed.rate_t_per_h", "required with control = \"rate\""),
        },
    };
    // One feed, or (segregated, full length only) `sizes` on the drive side and `sizes_nds` on
    // the non-drive side, each with half the mass in its half of the hopper.
    let parts: Vec<(&str, Vec<SizeClassEntry>, f64, f64, f64)> = match (&m.feed.sizes_nds, slice_m)
    {
        (Some(nds), None) => vec![
            (FEED_DS, sizes, -1.0, 0.0, 0.5),
            (
                FEED_NDS,
                size_classes("feed.sizes_nds", nds)?.0,
                0.0,
                1.0,
                0.5,
            ),
        ],
        _ => vec![(FEED, sizes, -1.0, 1.0, 1.0)],
    };
    let inlet_speed = non_negative("feed.inlet_speed_m_per_s", m.feed.inlet_speed_m_per_s)?;
    let period_s = positive("feed.period_s", m.feed.period_s)?;
    for (name, classes, lo, hi, part) in parts {
        out.factories.push(FactoryEntry {
            name: name.into(),
            material: m.feed.material.clone(),
            region: RegionEntry {
                box_: Some(BoxEntry {
                    min_m: [-0.5 * width_m + margin, lo * y_feed, z_bottom + margin],
                    max_m: [0.5 * width_m - margin, hi * y_feed, z_top - margin],
                }),
                cylinder: None,
            },
            diameter_m: None,
            sizes: Some(classes),
            fractions_by: FractionsByEntry::Volume,
            mass_rate_kg_per_s: mass_rate.map(|r| r * part),
            total_mass_kg: None,
            mass_kg: None,
            keep_mass_kg: keep.map(|k| k * part),
            keep_region: keep.map(|_| RegionEntry {
                box_: Some(BoxEntry {
                    min_m: [hopper_box_m.0[0], lo * side_y, hopper_box_m.0[2]],
                    max_m: [hopper_box_m.1[0], hi * side_y, hopper_box_m.1[2]],
                }),
                cylinder: None,
            }),
            velocity_m_per_s: [0.0, 0.0, -inlet_speed],
            period_s,
            start_s: 0.0,
            seed: None,
        });
    }

    // The throughput sensors: outlets at the sensor depth, as wide as the rolls ("rolls") and to
    // 1.25 L or more ("total" with the bypass on either side); everything wider falls into the
    // spill.
    let s = &m.sensors;
    let depth_m = positive("sensors.throughput_depth_mm", s.throughput_depth_mm)? * mm;
    let band_m = 0.05;
    let far = 10.0 * (diameter_m + full_length_m);
    let outlet = |name: &str, y0: f64, y1: f64, z0: f64, z1: f64| OutletEntry {
        name: name.into(),
        region: RegionEntry {
            box_: Some(BoxEntry {
                min_m: [-far, y0, z0],
                max_m: [far, y1, z1],
            }),
            cylinder: None,
        },
    };
    let z_sensor = -depth_m;
    let rolls_half = if slice_m.is_some() {
        far
    } else {
        0.5 * full_length_m
    };
    out.outlets.push(outlet(
        OUTLET_ROLLS,
        -rolls_half,
        rolls_half,
        z_sensor - band_m,
        z_sensor,
    ));
    if slice_m.is_none() {
        out.outlets.push(outlet(
            OUTLETS_BYPASS[0],
            -total_half_m,
            -rolls_half,
            z_sensor - band_m,
            z_sensor,
        ));
        out.outlets.push(outlet(
            OUTLETS_BYPASS[1],
            rolls_half,
            total_half_m,
            z_sensor - band_m,
            z_sensor,
        ));
    }
    out.outlets.push(outlet(
        OUTLET_SPILL,
        -far,
        far,
        z_sensor - far,
        z_sensor - band_m,
    ));

    // The floating roll and its cylinders.
    let p = &m.press;
    let mass_kg = positive("press.mass_kg", p.mass_kg)? * share;
    let bearing_m = match p.bearing_spacing_mm {
        Some(b) => positive("press.bearing_spacing_mm", b)? * mm,
        None => full_length_m + 0.4,
    };
    let fall_s = (2.0 * z_bottom / 9.81).sqrt();
    let release_s = match p.release_s {
        Some(t) => non_negative("press.release_s", t)?,
        None => fall_s + 0.05,
    };
    out.floating_roll = Some(FloatingRollEntry {
        body: FLOATING_ROLL.into(),
        mass_kg,
        // A solid cylinder's inertias, of the simulated length.
        yaw_inertia_kg_m2: mass_kg * (3.0 * radius_m * radius_m + length_m * length_m) / 12.0,
        spin_inertia_kg_m2: 0.5 * mass_kg * radius_m * radius_m,
        bearing_spacing_m: bearing_m,
        roll_length_m: length_m,
        initial_gap_m: gap0_m,
        zero_gap_m,
        skew: p.skew && slice_m.is_none(),
        skew_limit_rad: 0.02,
        spin: floating_spin,
        bearing_friction_torque_n_m: non_negative(
            "rolls.bearing_friction_torque_n_m",
            r.bearing_friction_torque_n_m,
        )?,
        // Stiff enough that the stop gives way by F/k ≈ 0.01 mm under the pilot's 1.12 MN.
        stop_stiffness_n_per_m: STOP_STIFFNESS_N_PER_M * share,
        stop_damping_n_s_per_m: STOP_DAMPING_N_S_PER_M * share,
        max_substep_s: 5e-7,
        release_s,
    });
    let force_n = positive("press.specific_force_n_per_mm2", p.specific_force_n_per_mm2)?
        * (diameter_m / mm)
        * (full_length_m / mm)
        * share;
    out.hydraulics = Some(match &file.hydraulics {
        None => HydraulicsEntry {
            constant: Some(ConstantForceEntry {
                force_n,
                drive_side_fraction: 0.5,
            }),
            accumulator: None,
            skew_control: None,
        },
        Some(given) => {
            let mut h = given.clone();
            if let Some(a) = &mut h.accumulator {
                // Same pressures on a slice's share of the piston and gas: the same stiffness
                // per unit length.
                a.piston_area_m2 *= share;
                a.precharge_volume_m3 *= share;
            }
            if let Some(cst) = &mut h.constant {
                cst.force_n *= share;
            }
            h
        }
    });

    // Gravity, the periodic slice, the duration.
    if m.tilt_deg.is_nan() || m.tilt_deg.abs() > 90.0 {
        return err(
            "tilt_deg",
            format!("must be between −90 and 90 degrees, got {}", m.tilt_deg),
        );
    }
    if m.tilt_deg != 0.0 {
        let t = m.tilt_deg.to_radians();
        let g = 9.81;
        out.simulation.gravity_m_per_s2 = [-g * t.sin(), 0.0, -g * t.cos()];
    }
    // The equivalent overburden: the column's top layer weighs more.
    if let Some(o) = &m.feed.overburden {
        let pressure_pa = positive("feed.overburden.pressure_kpa", o.pressure_kpa)? * 1e3;
        let depth_m = positive("feed.overburden.depth_mm", o.depth_mm)? * mm;
        let z_fill = z_top - headroom_m;
        // The layer may reach below the chute into the nip (a small fill), not below the gap.
        if depth_m >= z_fill {
            return err(
                "feed.overburden.depth_mm",
                format!(
                    "the layer must lie above the gap: the fill level is {:.0} mm above it",
                    z_fill / mm
                ),
            );
        }
        let g = out.simulation.gravity_m_per_s2;
        let g_norm = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
        if g_norm == 0.0 {
            return err("feed.overburden", "an overburden needs gravity");
        }
        let scale = pressure_pa / (bulk * depth_m) / g_norm;
        out.region_acceleration = Some(RegionAccelerationEntry {
            region: RegionEntry {
                box_: Some(BoxEntry {
                    min_m: [hopper_box_m.0[0], hopper_box_m.0[1], z_fill - depth_m],
                    max_m: [hopper_box_m.1[0], hopper_box_m.1[1], z_top],
                }),
                cylinder: None,
            },
            acceleration_m_per_s2: g.map(|c| c * scale),
        });
    }
    if let Some(w) = slice_m {
        out.simulation.periodic = Some(PeriodicEntry {
            axis: AxisEntry::Y,
            min_m: -0.5 * w,
            max_m: 0.5 * w,
        });
        out.simulation.duration_s = positive("quick.duration_s", m.quick.duration_s)?;
    }

    // Profile bins: the "total" sensor's width centred (the flow profile shows the bypass), or the
    // slice.
    let bin_target_m = positive("sensors.bin_width_mm", s.bin_width_mm)? * mm;
    let (bins, bin_width_m) = match slice_m {
        Some(w) => {
            let n = (w / bin_target_m).round().max(1.0) as usize;
            (n, w / n as f64)
        }
        None => (
            (2.0 * total_half_m / bin_target_m).ceil() as usize,
            bin_target_m,
        ),
    };
    let span_m = slice_m.unwrap_or(2.0 * total_half_m);
    if bins > MAX_PROFILE_BINS {
        return err(
            "sensors.bin_width_mm",
            format!(
                "{:e} mm makes {bins} axial profile bins over the {span_m:.4} m the sensors span; \
                 at most {MAX_PROFILE_BINS} are allowed (a width ≥ {:.3e} mm)",
                s.bin_width_mm,
                span_m / MAX_PROFILE_BINS as f64 / mm
            ),
        );
    }
    let layout = MachineLayout {
        diameter_m,
        length_m,
        speed_m_per_s: speed,
        periodic_slice: slice_m.is_some(),
        machine_length_m: full_length_m,
        initial_gap_m: gap0_m,
        bins_start_m: -0.5 * bins as f64 * bin_width_m,
        bin_width_m,
        bins,
        hopper_box_m,
        sample_interval_s: positive("sensors.sample_interval_s", s.sample_interval_s)?,
        steady_start_s: s.steady_start_s,
        steady_tolerance: positive("sensors.steady_tolerance", s.steady_tolerance)?,
        release_s,
    };
    Ok((out, layout))
}
