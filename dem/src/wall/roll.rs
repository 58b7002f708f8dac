//! Roll: a closed solid of revolution about the local y axis, with optional studs.
//!
//! The base surface is given by a piecewise-linear radius profile r(y) from `y_min` to `y_max`;
//! the end discs at `y_min` and `y_max` close the solid. Because the surface is axisymmetric,
//! the closest point to a sphere centre lies in the centre's own meridian half-plane
//! (ρ = √(x² + z²), y): it is found there on the closed outline
//! (0, y_min) → (r(y_min), y_min) → profile → (r(y_max), y_max) → (0, y_max) and rotated back to
//! the centre's azimuth.
//!
//! Studs are short solid cylinders standing radially on the base surface on a regular lattice
//! (see [`StudPattern`]). Azimuths θ are measured in the local x–z plane from +x towards +z, so a
//! point at radius ρ and azimuth θ is (ρ cos θ, y, ρ sin θ).
//!
//! Elements: 0 is the base surface (profile and end discs), 1 + row · n_around + k is the stud
//! `k` of row `row`.

use std::f64::consts::{PI, TAU};

use glam::{DVec2, DVec3};

use super::stud::closest_on_stud;
use super::{Touches, WallTouch};

/// Relative size (of the roll's radius) below which an offset has no usable direction.
const DIRECTION_EPS: f64 = 1e-10;

/// Relative slack of the stud-spacing checks, so that exactly touching studs are accepted.
const SPACING_SLACK: f64 = 1e-12;

/// One straight piece of the meridian outline, in (ρ, y) coordinates, m.
#[derive(Clone, Debug, PartialEq)]
struct Segment {
    start: DVec2,
    dir: DVec2,
    inv_length2: f64,
    /// Unit normal pointing out of the solid.
    outward: DVec2,
    box_lo: DVec2,
    box_hi: DVec2,
}

impl Segment {
    fn new(start: DVec2, end: DVec2) -> Self {
        let dir = end - start;
        Self {
            start,
            dir,
            inv_length2: 1.0 / dir.length_squared(),
            // The outline runs anticlockwise in the (ρ, y) plane (out along y_min, up the
            // profile, back along y_max), so the outside is on its right.
            outward: DVec2::new(dir.y, -dir.x).normalize(),
            box_lo: start.min(end),
            box_hi: start.max(end),
        }
    }

    /// Closest point to `p`, and whether it is inside the segment (not an end point).
    fn closest(&self, p: DVec2) -> (DVec2, bool) {
        let s = (p - self.start).dot(self.dir) * self.inv_length2;
        if s <= 0.0 {
            (self.start, false)
        } else if s >= 1.0 {
            (self.start + self.dir, false)
        } else {
            (self.start + s * self.dir, true)
        }
    }

    /// Squared distance from `p` to the segment's bounding box: a cheap lower bound.
    fn box_distance2(&self, p: DVec2) -> f64 {
        (self.box_lo - p)
            .max(p - self.box_hi)
            .max(DVec2::ZERO)
            .length_squared()
    }
}

/// Closest point on the surface to a point, in the meridian half-plane.
#[derive(Clone, Copy, Debug)]
struct Closest2d {
    /// The closest point (ρ, y), m.
    point: DVec2,
    /// Unit normal out of the solid at it, towards the query point when outside.
    normal: DVec2,
    /// Distance, m, negative inside the solid.
    signed_m: f64,
}

/// A regular lattice of cylindrical studs on a roll.
///
/// Stud `k` of row `j` stands at axial position y_j = `first_row_y_m` + j · `axial_pitch_m`
/// (j in 0..`n_rows`) and azimuth θ_jk = 2π (k + s_j) / `n_around` (k in 0..`n_around`), with the
/// stagger s_j = ½ on odd rows when `staggered` and 0 otherwise; θ is measured in the local x–z
/// plane from +x towards +z. The stud's axis is radial; its top disc lies at distance
/// r(y_j) + `height_m` from the roll axis and its bottom is buried in the roll.
#[derive(Clone, Debug, PartialEq)]
pub struct StudPattern {
    diameter_m: f64,
    height_m: f64,
    n_around: u32,
    axial_pitch_m: f64,
    staggered: bool,
    first_row_y_m: f64,
    n_rows: u32,
}

impl StudPattern {
    /// A lattice of studs of `diameter_m` and `height_m` (m), `n_around` per row, `n_rows` rows
    /// `axial_pitch_m` apart (m) from the row at `first_row_y_m` (local y, m), odd rows shifted
    /// by half a step when `staggered`.
    ///
    /// Checks here what needs no roll: positive sizes, and that studs of aligned rows (adjacent
    /// rows, or every other row when staggered) are at least a diameter apart axially. Spacing
    /// around the roll depends on its radius and is checked by [`Roll::with_studs`].
    pub fn new(
        diameter_m: f64,
        height_m: f64,
        n_around: u32,
        axial_pitch_m: f64,
        staggered: bool,
        first_row_y_m: f64,
        n_rows: u32,
    ) -> Result<Self, String> {
        if !(diameter_m.is_finite() && diameter_m > 0.0) {
            return Err(format!(
                "stud diameter {diameter_m} m must be finite and > 0"
            ));
        }
        if !(height_m.is_finite() && height_m > 0.0) {
            return Err(format!("stud height {height_m} m must be finite and > 0"));
        }
        if n_around == 0 {
            return Err("studs per row (n_around) must be at least 1".to_string());
        }
        if n_rows == 0 {
            return Err("stud rows (n_rows) must be at least 1".to_string());
        }
        if (n_around as u64) * (n_rows as u64) >= u32::MAX as u64 {
            return Err(format!(
                "{n_rows} rows × {n_around} studs do not fit the u32 element ids"
            ));
        }
        if !first_row_y_m.is_finite() {
            return Err(format!(
                "first stud row y = {first_row_y_m} m is not finite"
            ));
        }
        if !(axial_pitch_m.is_finite() && (axial_pitch_m > 0.0 || n_rows == 1)) {
            return Err(format!(
                "stud axial pitch {axial_pitch_m} m must be finite and > 0"
            ));
        }
        let min_pitch_m = diameter_m * (1.0 - SPACING_SLACK);
        if n_rows > 1 && !staggered && axial_pitch_m < min_pitch_m {
            return Err(format!(
                "stud axial pitch {axial_pitch_m} m is below the stud diameter {diameter_m} m: \
                 aligned rows overlap"
            ));
        }
        if n_rows > 2 && staggered && 2.0 * axial_pitch_m < min_pitch_m {
            return Err(format!(
                "twice the stud axial pitch {axial_pitch_m} m is below the stud diameter \
                 {diameter_m} m: every other (aligned) staggered row overlaps"
            ));
        }
        Ok(Self {
            diameter_m,
            height_m,
            n_around,
            axial_pitch_m,
            staggered,
            first_row_y_m,
            n_rows,
        })
    }

    /// A square-ish, non-staggered lattice covering `covered_fraction` of the surface of a
    /// cylindrical roll of `roll_radius_m` and `length_m` (m) with studs of `stud_diameter_m`
    /// and `height_m` (m). The rows are centred on y = 0 (a roll spanning −L/2..L/2).
    ///
    /// Rule: a square cell of side s = √(A / f), with A = π d²/4 the stud footprint and f the
    /// fraction, gives n_around = round(2πR / s) (at least 1); the axial pitch is then chosen so
    /// that one stud per lattice cell covers f exactly: p = A / (f · 2πR / n_around). As many
    /// rows as fit with the studs inside the length: n_rows = ⌊(L − d) / p⌋ + 1. The fraction
    /// holds on the lattice; the margins at the roll's ends are not counted. Fails when f is
    /// not in (0, π/4] or the rounding makes neighbouring studs overlap.
    pub fn from_area_fraction(
        roll_radius_m: f64,
        length_m: f64,
        stud_diameter_m: f64,
        height_m: f64,
        covered_fraction: f64,
    ) -> Result<Self, String> {
        if !(roll_radius_m.is_finite() && roll_radius_m > 0.0) {
            return Err(format!(
                "roll radius {roll_radius_m} m must be finite and > 0"
            ));
        }
        if !(stud_diameter_m.is_finite() && stud_diameter_m > 0.0) {
            return Err(format!(
                "stud diameter {stud_diameter_m} m must be finite and > 0"
            ));
        }
        if !(length_m.is_finite() && length_m >= stud_diameter_m) {
            return Err(format!(
                "roll length {length_m} m must be finite and at least the stud diameter \
                 {stud_diameter_m} m"
            ));
        }
        // π/4 is the densest square lattice: touching studs.
        if !(covered_fraction > 0.0 && covered_fraction <= PI / 4.0) {
            return Err(format!(
                "stud covered fraction {covered_fraction} must be in (0, π/4]"
            ));
        }
        let footprint_m2 = PI * stud_diameter_m * stud_diameter_m / 4.0;
        let cell_m = (footprint_m2 / covered_fraction).sqrt();
        let circumference_m = TAU * roll_radius_m;
        let n_around = (circumference_m / cell_m).round().clamp(1.0, 1e9) as u32;
        let spacing_m = circumference_m / n_around as f64;
        let pitch_m = footprint_m2 / (covered_fraction * spacing_m);
        let n_rows = (((length_m - stud_diameter_m) / pitch_m).floor() + 1.0).min(1e9) as u32;
        let first_row_y_m = -0.5 * (n_rows - 1) as f64 * pitch_m;
        // The same-row spacing at the base, as `Roll::with_studs` will check it on a cylinder.
        let radius_s_m = 0.5 * stud_diameter_m;
        if radius_s_m >= roll_radius_m {
            return Err(format!(
                "stud diameter {stud_diameter_m} m is too large for roll radius {roll_radius_m} m"
            ));
        }
        let bottom_m = (roll_radius_m * roll_radius_m - radius_s_m * radius_s_m).sqrt();
        if !same_row_clear(bottom_m, n_around, stud_diameter_m) {
            return Err(format!(
                "{n_around} studs of {stud_diameter_m} m around a roll of radius \
                 {roll_radius_m} m overlap: covered fraction {covered_fraction} is too high"
            ));
        }
        Self::new(
            stud_diameter_m,
            height_m,
            n_around,
            pitch_m,
            false,
            first_row_y_m,
            n_rows,
        )
    }

    /// Stud diameter, m.
    pub fn diameter_m(&self) -> f64 {
        self.diameter_m
    }

    /// Stud height above the base surface (at the stud's axis), m.
    pub fn height_m(&self) -> f64 {
        self.height_m
    }

    /// Studs per row (around the circumference).
    pub fn n_around(&self) -> u32 {
        self.n_around
    }

    /// Axial distance between rows, m.
    pub fn axial_pitch_m(&self) -> f64 {
        self.axial_pitch_m
    }

    /// Whether odd rows are shifted by half a step around.
    pub fn staggered(&self) -> bool {
        self.staggered
    }

    /// Axial position (local y) of row 0, m.
    pub fn first_row_y_m(&self) -> f64 {
        self.first_row_y_m
    }

    /// Number of rows.
    pub fn n_rows(&self) -> u32 {
        self.n_rows
    }

    /// Total number of studs.
    pub fn stud_count(&self) -> u32 {
        self.n_rows * self.n_around
    }

    /// Axial position (local y) of row `row`, m.
    pub fn row_y_m(&self, row: u32) -> f64 {
        self.first_row_y_m + row as f64 * self.axial_pitch_m
    }

    /// Azimuth of stud `k` of row `row`, rad, from +x towards +z.
    pub fn angle_rad(&self, row: u32, k: u32) -> f64 {
        TAU * (k as f64 + self.stagger(row)) / self.n_around as f64
    }

    /// Contact element of stud `k` of row `row` (0 is the roll's base surface).
    pub fn element(&self, row: u32, k: u32) -> u32 {
        1 + row * self.n_around + k
    }

    /// The stagger of a row, in steps around.
    fn stagger(&self, row: u32) -> f64 {
        if self.staggered && row % 2 == 1 {
            0.5
        } else {
            0.0
        }
    }
}

/// True when studs of `diameter_m`, `n_around` to a row, are clear of each other above the
/// radius `bottom_m` (their axes are then at least a diameter apart there).
fn same_row_clear(bottom_m: f64, n_around: u32, diameter_m: f64) -> bool {
    n_around < 2
        || 2.0 * bottom_m * (PI / n_around as f64).sin() >= diameter_m * (1.0 - SPACING_SLACK)
}

/// A stud row's geometry on its roll.
#[derive(Clone, Debug, PartialEq)]
struct StudRow {
    y_m: f64,
    /// Distance from the roll axis to the stud's bottom, m: buried under the whole footprint.
    bottom_m: f64,
    /// Distance from the roll axis to the stud's top disc, m.
    top_m: f64,
    /// Largest azimuth difference between a stud point and the stud's axis, rad.
    half_angle_rad: f64,
}

/// Studs placed on a roll: the pattern and what the contact search precomputes from it.
#[derive(Clone, Debug, PartialEq)]
struct StudLayout {
    pattern: StudPattern,
    rows: Vec<StudRow>,
    /// (cos θ, sin θ) of stud k of even rows at index k, of odd (staggered) rows at n + k.
    directions: Vec<DVec2>,
    /// Largest distance of a stud point from the roll axis, m.
    envelope_radius_m: f64,
    /// Axial extent of all studs, m.
    y_lo_m: f64,
    y_hi_m: f64,
}

impl StudLayout {
    /// The touch of one stud with a sphere, if any (the stud's top disc and side; its bottom is
    /// buried, so a centre below it, inside the roll, is left to the base surface). The stud
    /// coordinates are t along the radial axis and the lateral offset (tangential, axial).
    fn stud_touch(&self, row: usize, k: usize, centre: DVec3, radius_m: f64) -> Option<WallTouch> {
        let n = self.pattern.n_around as usize;
        let r = &self.rows[row];
        let odd = self.pattern.staggered && row % 2 == 1;
        let d = self.directions[if odd { n + k } else { k }];
        // Stud frame: radial axis, tangential (increasing θ) and axial directions.
        let axis = DVec3::new(d.x, 0.0, d.y);
        let tangent = DVec3::new(-d.y, 0.0, d.x);
        let t = centre.x * d.x + centre.z * d.y;
        let lateral = DVec2::new(centre.z * d.x - centre.x * d.y, centre.y - r.y_m);
        let c = closest_on_stud(
            t,
            lateral,
            r.bottom_m,
            r.top_m,
            0.5 * self.pattern.diameter_m,
            radius_m,
            DIRECTION_EPS * r.top_m,
        )?;
        let to_3d = |t: f64, lateral: DVec2| axis * t + tangent * lateral.x + DVec3::Y * lateral.y;
        Some(WallTouch {
            element: self.pattern.element(row as u32, k as u32),
            point: to_3d(c.t_m, c.lateral_m) + DVec3::Y * r.y_m,
            normal: to_3d(c.normal_t, c.normal_lateral),
            overlap_m: radius_m - c.signed_m,
        })
    }

    /// Appends the touches of a sphere with the studs, visiting only those it can reach.
    fn touches(&self, centre: DVec3, rho_m: f64, radius_m: f64, out: &mut Touches) {
        if rho_m - radius_m >= self.envelope_radius_m
            || centre.y - radius_m >= self.y_hi_m
            || centre.y + radius_m <= self.y_lo_m
        {
            return;
        }
        let p = &self.pattern;
        // Rows: a stud spans y_j ± d/2, so only rows within radius + d/2 of the centre.
        let reach_y_m = radius_m + 0.5 * p.diameter_m;
        let (row_lo, row_hi) = if p.n_rows == 1 {
            (0, 0)
        } else {
            let lo = ((centre.y - reach_y_m - p.first_row_y_m) / p.axial_pitch_m)
                .ceil()
                .max(0.0);
            let hi = ((centre.y + reach_y_m - p.first_row_y_m) / p.axial_pitch_m)
                .floor()
                .min((p.n_rows - 1) as f64);
            if lo > hi {
                return;
            }
            (lo as usize, hi as usize)
        };
        // Around: the sphere's points lie within `sphere_reach` of its azimuth, a stud's
        // within `half_angle` of its own; a sphere enclosing the axis reaches every azimuth.
        let n = p.n_around as i64;
        let step_rad = TAU / n as f64;
        let theta_rad = centre.z.atan2(centre.x);
        let sphere_reach_rad = if rho_m > radius_m {
            (radius_m / rho_m).asin()
        } else {
            PI
        };
        for row in row_lo..=row_hi {
            if (centre.y - self.rows[row].y_m).abs() >= reach_y_m {
                continue;
            }
            // Slightly widened so that round-off never drops a stud at the edge of reach.
            let reach_rad = (sphere_reach_rad + self.rows[row].half_angle_rad) * (1.0 + 1e-9);
            let (k_first, count) = if reach_rad >= PI {
                (0, n)
            } else {
                let k_centre = theta_rad / step_rad - p.stagger(row as u32);
                let lo = (k_centre - reach_rad / step_rad).ceil() as i64;
                let hi = (k_centre + reach_rad / step_rad).floor() as i64;
                (lo, (hi - lo + 1).min(n))
            };
            for i in 0..count {
                let k = (k_first + i).rem_euclid(n) as usize;
                if let Some(touch) = self.stud_touch(row, k, centre, radius_m) {
                    out.push(touch);
                }
            }
        }
    }
}

/// A roll: a closed solid of revolution about the local y axis with an axial radius profile
/// and optional studs (see the module documentation for the frame and element conventions).
#[derive(Clone, Debug, PartialEq)]
pub struct Roll {
    /// The radius profile as given: (y, radius) points, m.
    profile: Vec<(f64, f64)>,
    /// The closed meridian outline, end discs included.
    segments: Vec<Segment>,
    y_min_m: f64,
    y_max_m: f64,
    max_radius_m: f64,
    studs: Option<StudLayout>,
}

impl Roll {
    /// A roll from its radius profile: `(y_m, radius_m)` points with strictly increasing y and
    /// radius > 0 (at least 2), joined by straight lines; the end discs close it.
    pub fn new(profile: &[(f64, f64)]) -> Result<Self, String> {
        if profile.len() < 2 {
            return Err(format!(
                "a roll profile needs at least 2 points, got {}",
                profile.len()
            ));
        }
        for (i, &(y_m, radius_m)) in profile.iter().enumerate() {
            if !y_m.is_finite() {
                return Err(format!("roll profile point {i}: y = {y_m} m is not finite"));
            }
            if !(radius_m.is_finite() && radius_m > 0.0) {
                return Err(format!(
                    "roll profile point {i}: radius {radius_m} m must be finite and > 0"
                ));
            }
            if i > 0 && y_m <= profile[i - 1].0 {
                return Err(format!(
                    "roll profile point {i}: y = {y_m} m does not increase (previous {} m)",
                    profile[i - 1].0
                ));
            }
        }
        let (y_min_m, y_max_m) = (profile[0].0, profile[profile.len() - 1].0);
        let mut outline = Vec::with_capacity(profile.len() + 2);
        outline.push(DVec2::new(0.0, y_min_m));
        outline.extend(profile.iter().map(|&(y, r)| DVec2::new(r, y)));
        outline.push(DVec2::new(0.0, y_max_m));
        let segments = outline
            .windows(2)
            .map(|w| Segment::new(w[0], w[1]))
            .collect();
        Ok(Self {
            profile: profile.to_vec(),
            segments,
            y_min_m,
            y_max_m,
            max_radius_m: profile.iter().map(|p| p.1).fold(0.0, f64::max),
            studs: None,
        })
    }

    /// A plain cylinder of `radius_m` from `y_min_m` to `y_max_m` (m).
    pub fn cylinder(radius_m: f64, y_min_m: f64, y_max_m: f64) -> Result<Self, String> {
        Self::new(&[(y_min_m, radius_m), (y_max_m, radius_m)])
    }

    /// This roll with studs on it. Every stud must lie within the roll's length and be
    /// narrower than the roll, and no two studs may overlap above the base surface (checked
    /// conservatively: their axes must be a diameter apart where the studs emerge).
    pub fn with_studs(mut self, pattern: StudPattern) -> Result<Self, String> {
        let radius_s_m = 0.5 * pattern.diameter_m;
        let mut rows = Vec::with_capacity(pattern.n_rows as usize);
        for row in 0..pattern.n_rows {
            let y_m = pattern.row_y_m(row);
            let (lo_m, hi_m) = (y_m - radius_s_m, y_m + radius_s_m);
            if lo_m < self.y_min_m || hi_m > self.y_max_m {
                return Err(format!(
                    "stud row {row} spans y = {lo_m} m..{hi_m} m, outside the roll \
                     ({} m..{} m)",
                    self.y_min_m, self.y_max_m
                ));
            }
            let min_radius_m = self.min_radius_between_m(lo_m, hi_m);
            if radius_s_m >= min_radius_m {
                return Err(format!(
                    "stud diameter {} m is too large for the roll radius {min_radius_m} m at \
                     row {row}",
                    pattern.diameter_m
                ));
            }
            // The base surface under the footprint (lateral offset ≤ d/2, radius ≥ the least
            // radius there) is never nearer the axis than this, so the bottom stays buried.
            let bottom_m = (min_radius_m * min_radius_m - radius_s_m * radius_s_m).sqrt();
            let top_m = self.radius_at_m(y_m).unwrap_or(min_radius_m) + pattern.height_m;
            rows.push(StudRow {
                y_m,
                bottom_m,
                top_m,
                half_angle_rad: (radius_s_m / bottom_m).atan(),
            });
        }
        check_spacing(&pattern, &rows)?;
        let n = pattern.n_around;
        let mut directions = Vec::with_capacity(2 * n as usize);
        for row in 0..2 {
            for k in 0..n {
                let (sin, cos) = pattern.angle_rad(row, k).sin_cos();
                directions.push(DVec2::new(cos, sin));
            }
        }
        let envelope_radius_m = rows
            .iter()
            .map(|r| r.top_m.hypot(radius_s_m))
            .fold(0.0, f64::max);
        self.studs = Some(StudLayout {
            y_lo_m: pattern.row_y_m(0) - radius_s_m,
            y_hi_m: pattern.row_y_m(pattern.n_rows - 1) + radius_s_m,
            pattern,
            rows,
            directions,
            envelope_radius_m,
        });
        Ok(self)
    }

    /// The radius profile as given: (y, radius) points, m.
    pub fn profile(&self) -> &[(f64, f64)] {
        &self.profile
    }

    /// Axial position of the lower end disc, m.
    pub fn y_min_m(&self) -> f64 {
        self.y_min_m
    }

    /// Axial position of the upper end disc, m.
    pub fn y_max_m(&self) -> f64 {
        self.y_max_m
    }

    /// Largest radius of the base surface (studs excluded), m.
    pub fn max_radius_m(&self) -> f64 {
        self.max_radius_m
    }

    /// Largest distance of any point of the roll (studs included) from its axis, m: a stud's
    /// top rim, √((r + h)² + (d/2)²), when it has studs.
    pub fn envelope_radius_m(&self) -> f64 {
        self.studs.as_ref().map_or(self.max_radius_m, |s| {
            s.envelope_radius_m.max(self.max_radius_m)
        })
    }

    /// The studs, if any.
    pub fn studs(&self) -> Option<&StudPattern> {
        self.studs.as_ref().map(|s| &s.pattern)
    }

    /// Radius of the base surface at axial position `y_m` (m), m; `None` beyond the ends.
    pub fn radius_at_m(&self, y_m: f64) -> Option<f64> {
        if !(y_m >= self.y_min_m && y_m <= self.y_max_m) {
            return None;
        }
        let i = self.profile.partition_point(|p| p.0 <= y_m);
        if i >= self.profile.len() {
            return Some(self.profile[self.profile.len() - 1].1);
        }
        let (y0, r0) = self.profile[i - 1];
        let (y1, r1) = self.profile[i];
        Some(r0 + (r1 - r0) * (y_m - y0) / (y1 - y0))
    }

    /// Least base radius over the axial range `lo_m..=hi_m` (inside the roll), m.
    fn min_radius_between_m(&self, lo_m: f64, hi_m: f64) -> f64 {
        // Piecewise linear: the least value is at an end of the range or a profile point.
        self.profile
            .iter()
            .filter(|p| p.0 > lo_m && p.0 < hi_m)
            .map(|p| p.1)
            .chain(self.radius_at_m(lo_m))
            .chain(self.radius_at_m(hi_m))
            .fold(f64::INFINITY, f64::min)
    }

    /// Closest point of the base surface to the meridian point `p` = (ρ, y).
    fn closest_2d(&self, p: DVec2) -> Closest2d {
        let mut best = DVec2::ZERO;
        let mut best_d2 = f64::INFINITY;
        let mut best_segment = 0;
        let mut best_interior = false;
        for (i, s) in self.segments.iter().enumerate() {
            if s.box_distance2(p) >= best_d2 {
                continue;
            }
            let (c, interior) = s.closest(p);
            let d2 = c.distance_squared(p);
            if d2 < best_d2 {
                best_d2 = d2;
                best = c;
                best_segment = i;
                best_interior = interior;
            }
        }
        let distance_m = best_d2.sqrt();
        let inside = self.radius_at_m(p.y).is_some_and(|r| p.x < r);
        // Off a segment's interior the normal is the segment's own (exact); off a corner it
        // is along the offset, unless the offset is too short to have a direction.
        let normal = if best_interior || distance_m <= DIRECTION_EPS * self.max_radius_m {
            self.segments[best_segment].outward
        } else {
            let away = (p - best) / distance_m;
            if inside {
                -away
            } else {
                away
            }
        };
        Closest2d {
            point: best,
            normal,
            signed_m: if inside { -distance_m } else { distance_m },
        }
    }

    /// Distance from the meridian point `p` to the box [0, max radius] × [y_min, y_max] that
    /// holds the base surface, m (0 inside it).
    fn base_box_distance_m(&self, p: DVec2) -> f64 {
        let gap_rho = (p.x - self.max_radius_m).max(0.0);
        let gap_y = (self.y_min_m - p.y).max(p.y - self.y_max_m).max(0.0);
        gap_rho.hypot(gap_y)
    }

    /// Appends the touches of a sphere of `radius_m` centred at `centre` (local frame): the
    /// base surface (element 0; overlap = radius + depth with the outward normal when the
    /// centre is inside the solid) and each stud it overlaps.
    pub fn touches(&self, centre: DVec3, radius_m: f64, out: &mut Touches) {
        let rho_m = centre.x.hypot(centre.z);
        let p = DVec2::new(rho_m, centre.y);
        if self.base_box_distance_m(p) < radius_m {
            let c = self.closest_2d(p);
            if c.signed_m < radius_m {
                // On the axis every azimuth is as good: take +x.
                let radial = if rho_m > DIRECTION_EPS * self.max_radius_m {
                    DVec3::new(centre.x / rho_m, 0.0, centre.z / rho_m)
                } else {
                    DVec3::X
                };
                out.push(WallTouch {
                    element: 0,
                    point: radial * c.point.x + DVec3::Y * c.point.y,
                    normal: radial * c.normal.x + DVec3::Y * c.normal.y,
                    overlap_m: radius_m - c.signed_m,
                });
            }
        }
        if let Some(studs) = &self.studs {
            studs.touches(centre, rho_m, radius_m, out);
        }
    }

    /// A lower bound of the distance from `point` (local frame) to the roll, m (≤ 0 inside:
    /// minus the depth inside the base solid, at most 0 inside a stud):
    /// the lesser of the exact signed distance to the base surface and the distance to the
    /// cylinder that holds the studs (envelope radius, axial extent of the stud rows). It depends only on the point's radius and y, so it is
    /// invariant under rotation about y.
    pub fn distance_bound(&self, point: DVec3) -> f64 {
        let p = DVec2::new(point.x.hypot(point.z), point.y);
        // Exact for the base: the segment loop skips far segments, and a tight bound keeps
        // the candidate lists short.
        let base_m = self.closest_2d(p).signed_m;
        match &self.studs {
            None => base_m,
            Some(s) => {
                let gap_rho = (p.x - s.envelope_radius_m).max(0.0);
                let gap_y = (s.y_lo_m - p.y).max(p.y - s.y_hi_m).max(0.0);
                base_m.min(gap_rho.hypot(gap_y))
            }
        }
    }
}

/// Checks that no two studs overlap above the base, given the rows' geometry. Two studs are
/// clear when their axes, followed outwards from the lower of their bottoms, stay at least a
/// diameter apart; the closest approach of two radial axes is there, so it suffices to check
/// it for the nearest neighbours: in the row, in the adjacent row, and two rows on (staggered).
fn check_spacing(pattern: &StudPattern, rows: &[StudRow]) -> Result<(), String> {
    let d_m = pattern.diameter_m;
    let min_m = d_m * (1.0 - SPACING_SLACK);
    let n = pattern.n_around;
    for (j, row) in rows.iter().enumerate() {
        if !same_row_clear(row.bottom_m, n, d_m) {
            return Err(format!(
                "{n} studs of {d_m} m around row {j} (axes {} m from the roll axis at the base) \
                 overlap",
                row.bottom_m
            ));
        }
        if let Some(next) = rows.get(j + 1) {
            // Angle between the nearest studs of adjacent rows.
            let angle_rad = if pattern.staggered {
                PI / n as f64
            } else {
                0.0
            };
            let bottom_m = row.bottom_m.min(next.bottom_m);
            let around_m = 2.0 * bottom_m * (0.5 * angle_rad).sin();
            let gap_m = pattern.axial_pitch_m.hypot(around_m);
            if gap_m < min_m {
                return Err(format!(
                    "studs of rows {j} and {} are {gap_m} m apart at the base, less than their \
                     diameter {d_m} m",
                    j + 1
                ));
            }
        }
    }
    // Aligned staggered rows two apart were checked by `StudPattern::new`.
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;
    use crate::wall::test_support::{close, close3};
    use glam::DQuat;

    /// Unit radial direction at azimuth `theta_rad`.
    fn radial(theta_rad: f64) -> DVec3 {
        DVec3::new(theta_rad.cos(), 0.0, theta_rad.sin())
    }

    /// Unit tangential direction (increasing azimuth) at `theta_rad`.
    fn tangential(theta_rad: f64) -> DVec3 {
        DVec3::new(-theta_rad.sin(), 0.0, theta_rad.cos())
    }

    fn all_touches(roll: &Roll, centre: DVec3, radius_m: f64) -> Vec<WallTouch> {
        let mut out = Touches::new();
        roll.touches(centre, radius_m, &mut out);
        let mut v = out.as_slice().to_vec();
        v.sort_by_key(|t| t.element);
        v
    }

    fn one_touch(roll: &Roll, centre: DVec3, radius_m: f64) -> WallTouch {
        let v = all_touches(roll, centre, radius_m);
        assert_eq!(v.len(), 1, "centre {centre}: {v:?}");
        v[0]
    }

    fn cylinder() -> Roll {
        Roll::cylinder(0.5, -0.4, 0.4).unwrap()
    }

    #[test]
    fn cylinder_side() {
        let roll = cylinder();
        let theta = 40f64.to_radians();
        let t = one_touch(&roll, radial(theta) * 0.52 + DVec3::Y * 0.1, 0.03);
        assert_eq!(t.element, 0);
        close3(t.point, radial(theta) * 0.5 + DVec3::Y * 0.1, 1e-15);
        close3(t.normal, radial(theta), 1e-15);
        close(t.overlap_m, 0.01, 1e-15);
    }

    #[test]
    fn end_faces() {
        let roll = cylinder();
        let t = one_touch(&roll, DVec3::new(0.1, 0.42, -0.2), 0.05);
        close3(t.point, DVec3::new(0.1, 0.4, -0.2), 1e-15);
        close3(t.normal, DVec3::Y, 1e-15);
        close(t.overlap_m, 0.03, 1e-15);
        let t = one_touch(&roll, DVec3::new(-0.3, -0.41, 0.0), 0.05);
        close3(t.point, DVec3::new(-0.3, -0.4, 0.0), 1e-15);
        close3(t.normal, -DVec3::Y, 1e-15);
        close(t.overlap_m, 0.04, 1e-15);
        // On the axis.
        let t = one_touch(&roll, DVec3::new(0.0, 0.43, 0.0), 0.05);
        close3(t.point, DVec3::new(0.0, 0.4, 0.0), 1e-15);
        close3(t.normal, DVec3::Y, 1e-15);
        close(t.overlap_m, 0.02, 1e-15);
    }

    #[test]
    fn edge_circle() {
        let roll = cylinder();
        let theta = -110f64.to_radians();
        // Offset (0.03, 0.04) from the rim (0.5, 0.4): distance 0.05.
        let t = one_touch(&roll, radial(theta) * 0.53 + DVec3::Y * 0.44, 0.06);
        close3(t.point, radial(theta) * 0.5 + DVec3::Y * 0.4, 1e-15);
        close3(t.normal, radial(theta) * 0.6 + DVec3::Y * 0.8, 1e-14);
        close(t.overlap_m, 0.01, 1e-14);
        let mut out = Touches::new();
        roll.touches(radial(theta) * 0.53 + DVec3::Y * 0.44, 0.0499, &mut out);
        assert!(out.is_empty());
    }

    #[test]
    fn inside_the_solid() {
        let roll = cylinder();
        let theta = 200f64.to_radians();
        // 0.05 under the side, far from the ends.
        let t = one_touch(&roll, radial(theta) * 0.45, 0.01);
        close3(t.point, radial(theta) * 0.5, 1e-15);
        close3(t.normal, radial(theta), 1e-15);
        close(t.overlap_m, 0.06, 1e-15);
        // 0.02 under the upper end disc.
        let t = one_touch(&roll, radial(theta) * 0.1 + DVec3::Y * 0.38, 0.01);
        close3(t.point, radial(theta) * 0.1 + DVec3::Y * 0.4, 1e-15);
        close3(t.normal, DVec3::Y, 1e-15);
        close(t.overlap_m, 0.03, 1e-15);
        // On the axis, under the lower end.
        let t = one_touch(&roll, DVec3::new(0.0, -0.39, 0.0), 0.01);
        close3(t.point, DVec3::new(0.0, -0.4, 0.0), 1e-15);
        close3(t.normal, -DVec3::Y, 1e-15);
        close(t.overlap_m, 0.02, 1e-15);
        // Exactly on the side: full radius, outward normal.
        let t = one_touch(&roll, DVec3::new(0.0, 0.0, 0.5), 0.01);
        close3(t.normal, DVec3::Z, 1e-15);
        close(t.overlap_m, 0.01, 1e-15);
        assert!(roll.distance_bound(radial(theta) * 0.45) < 0.0);
        close(roll.distance_bound(radial(theta) * 0.45), -0.05, 1e-15);
    }

    #[test]
    fn tapered_profile() {
        // A cone from radius 0.5 at y = 0 to 0.4 at y = 1. In the meridian plane the side runs
        // A = (0.5, 0) → B = (0.4, 1), direction (−0.1, 1), |AB|² = 1.01. For P = (0.7, 0.5):
        // AP·AB = −0.02 + 0.5 = 0.48, s = 48/101, closest C = (0.5 − 4.8/101, 48/101)
        // = (45.7/101, 48/101); distance = AP·n with n = (1, 0.1)/√1.01: 0.25/√1.01.
        let roll = Roll::new(&[(0.0, 0.5), (1.0, 0.4)]).unwrap();
        let theta = 30f64.to_radians();
        let t = one_touch(&roll, radial(theta) * 0.7 + DVec3::Y * 0.5, 0.3);
        let sqrt101 = 1.01f64.sqrt();
        close3(
            t.point,
            radial(theta) * (45.7 / 101.0) + DVec3::Y * (48.0 / 101.0),
            1e-15,
        );
        close3(t.normal, (radial(theta) + DVec3::Y * 0.1) / sqrt101, 1e-15);
        close(t.overlap_m, 0.3 - 0.25 / sqrt101, 1e-15);
        close(
            roll.distance_bound(radial(theta) * 0.7 + DVec3::Y * 0.5),
            0.25 / sqrt101,
            1e-15,
        );
        close(roll.radius_at_m(0.25).unwrap(), 0.475, 1e-15);
    }

    /// A worn roll: radius 0.5 at the ends, worn 10 mm deep in the middle along a parabola,
    /// sampled at 41 points over y ∈ [−0.5, 0.5].
    fn worn() -> Roll {
        let profile: Vec<(f64, f64)> = (0..=40)
            .map(|i| {
                let y = -0.5 + i as f64 / 40.0;
                (y, 0.5 - 0.01 * (1.0 - 4.0 * y * y))
            })
            .collect();
        Roll::new(&profile).unwrap()
    }

    #[test]
    fn parabolic_worn_profile() {
        let roll = worn();
        // The segment from y = 0.1 to y = 0.125: radii 0.4904 and 0.490625.
        let (y0, r0): (f64, f64) = (0.1, 0.5 - 0.01 * (1.0 - 0.04));
        let (y1, r1) = (0.125, 0.5 - 0.01 * (1.0 - 0.0625));
        let (dy, dr) = (y1 - y0, r1 - r0);
        let length = dy.hypot(dr);
        // Outward normal in (ρ, y): (dy, −dr) / length.
        let (n_rho, n_y) = (dy / length, -dr / length);
        let theta = 75f64.to_radians();
        let mid = radial(theta) * (0.5 * (r0 + r1)) + DVec3::Y * (0.5 * (y0 + y1));
        let normal = radial(theta) * n_rho + DVec3::Y * n_y;
        // 2 mm out along the normal: well inside the profile's 12.5 m radius of curvature.
        let t = one_touch(&roll, mid + normal * 0.002, 0.005);
        close3(t.point, mid, 1e-15);
        close3(t.normal, normal, 1e-13);
        close(t.overlap_m, 0.003, 1e-15);
        // And 1 mm inside.
        let t = one_touch(&roll, mid - normal * 0.001, 0.005);
        close3(t.point, mid, 1e-15);
        close3(t.normal, normal, 1e-12);
        close(t.overlap_m, 0.006, 1e-15);
        // Worn 10 mm in the middle.
        close(roll.radius_at_m(0.0).unwrap(), 0.49, 1e-15);
        close(roll.max_radius_m(), 0.5, 1e-15);
    }

    #[test]
    fn closest_point_matches_dense_sampling() {
        // The exact meridian distance against a dense sampling of the outline of the worn roll.
        let roll = worn();
        let mut outline = vec![DVec2::new(0.0, -0.5)];
        outline.extend(roll.profile().iter().map(|&(y, r)| DVec2::new(r, y)));
        outline.push(DVec2::new(0.0, 0.5));
        let mut samples = Vec::new();
        for w in outline.windows(2) {
            for i in 0..2000 {
                samples.push(w[0] + (w[1] - w[0]) * (i as f64 / 2000.0));
            }
        }
        samples.push(*outline.last().unwrap());
        let mut rng = SplitMix64::new(5);
        for _ in 0..300 {
            let p = DVec2::new(rng.uniform(0.0, 0.8), rng.uniform(-0.8, 0.8));
            let c = roll.closest_2d(p);
            let sampled = samples
                .iter()
                .map(|q| q.distance(p))
                .fold(f64::INFINITY, f64::min);
            // Sample spacing ≤ 0.5/2000 m, so the sampled distance is at most 1.3e-4 m longer.
            assert!(c.signed_m.abs() <= sampled + 1e-15, "at {p}");
            assert!(sampled - c.signed_m.abs() < 1.3e-4, "at {p}");
            let inside = p.y > -0.5 && p.y < 0.5 && p.x < roll.radius_at_m(p.y).unwrap();
            assert_eq!(c.signed_m < 0.0, inside, "at {p}");
            close(c.point.distance(p), c.signed_m.abs(), 1e-15);
        }
    }

    /// Cylinder of radius 0.5 over y ∈ [−0.4, 0.4], 60 studs of 20 mm × 10 mm per row, 15 rows
    /// 50 mm apart from y = −0.35.
    fn studded(staggered: bool) -> Roll {
        let pattern = StudPattern::new(0.02, 0.01, 60, 0.05, staggered, -0.35, 15).unwrap();
        cylinder().with_studs(pattern).unwrap()
    }

    #[test]
    fn sphere_above_stud_top() {
        let roll = studded(true);
        let p = roll.studs().unwrap().clone();
        // Row 3 is odd: stud 7 stands at (7 + ½) · 6° = 45°.
        let theta = p.angle_rad(3, 7);
        close(theta, 45f64.to_radians(), 1e-15);
        let y = p.row_y_m(3);
        close(y, -0.2, 1e-15);
        let t = one_touch(&roll, radial(theta) * 0.514 + DVec3::Y * y, 0.005);
        assert_eq!(t.element, 1 + 3 * 60 + 7);
        assert_eq!(t.element, p.element(3, 7));
        close3(t.point, radial(theta) * 0.51 + DVec3::Y * y, 1e-15);
        close3(t.normal, radial(theta), 1e-15);
        close(t.overlap_m, 0.001, 1e-15);
        // Off-centre over the top disc: still the axial (radial) normal.
        let c = radial(theta) * 0.513 + tangential(theta) * 0.006 + DVec3::Y * (y - 0.004);
        let t = one_touch(&roll, c, 0.005);
        close3(t.normal, radial(theta), 1e-15);
        close(t.overlap_m, 0.002, 1e-15);
    }

    #[test]
    fn sphere_beside_stud_side() {
        let roll = studded(false);
        let p = roll.studs().unwrap().clone();
        let (row, k) = (8, 13);
        let theta = p.angle_rad(row, k);
        let y = p.row_y_m(row);
        // Axially beside: 13 mm from the axis, 3 mm from the side.
        let t = one_touch(&roll, radial(theta) * 0.505 + DVec3::Y * (y + 0.013), 0.004);
        assert_eq!(t.element, p.element(row, k));
        close3(
            t.point,
            radial(theta) * 0.505 + DVec3::Y * (y + 0.01),
            1e-15,
        );
        close3(t.normal, DVec3::Y, 1e-15);
        close(t.overlap_m, 0.001, 1e-15);
        // Beside it around the roll.
        let c = radial(theta) * 0.505 - tangential(theta) * 0.013 + DVec3::Y * y;
        let t = one_touch(&roll, c, 0.004);
        close3(
            t.point,
            radial(theta) * 0.505 - tangential(theta) * 0.01 + DVec3::Y * y,
            1e-15,
        );
        close3(t.normal, -tangential(theta), 1e-15);
        close(t.overlap_m, 0.001, 1e-15);
        // The top rim: 3 mm over the top, 4 mm out from the side.
        let c = radial(theta) * 0.513 + DVec3::Y * (y - 0.014);
        let t = one_touch(&roll, c, 0.006);
        close3(t.point, radial(theta) * 0.51 + DVec3::Y * (y - 0.01), 1e-15);
        close3(t.normal, radial(theta) * 0.6 - DVec3::Y * 0.8, 1e-13);
        close(t.overlap_m, 0.001, 1e-14);
    }

    #[test]
    fn concave_corner_gives_two_touches() {
        let roll = studded(false);
        let p = roll.studs().unwrap().clone();
        let theta = p.angle_rad(2, 30);
        let y = p.row_y_m(2);
        let v = all_touches(&roll, radial(theta) * 0.503 + DVec3::Y * (y + 0.012), 0.004);
        assert_eq!(v.len(), 2, "{v:?}");
        assert_eq!(v[0].element, 0);
        close3(v[0].normal, radial(theta), 1e-15);
        close(v[0].overlap_m, 0.001, 1e-15);
        assert_eq!(v[1].element, p.element(2, 30));
        close3(v[1].normal, DVec3::Y, 1e-15);
        close(v[1].overlap_m, 0.002, 1e-15);
    }

    #[test]
    fn inside_a_stud() {
        let roll = studded(false);
        let p = roll.studs().unwrap().clone();
        let theta = p.angle_rad(5, 0);
        let y = p.row_y_m(5);
        // 2 mm under the top, 8 mm from the side: out through the top.
        let t = one_touch(&roll, radial(theta) * 0.508 + DVec3::Y * (y + 0.002), 0.001);
        close3(
            t.point,
            radial(theta) * 0.51 + DVec3::Y * (y + 0.002),
            1e-15,
        );
        close3(t.normal, radial(theta), 1e-15);
        close(t.overlap_m, 0.003, 1e-15);
        // 6 mm under the top, 1 mm from the side: out through the side.
        let t = one_touch(&roll, radial(theta) * 0.504 + DVec3::Y * (y - 0.009), 0.001);
        close3(
            t.point,
            radial(theta) * 0.504 + DVec3::Y * (y - 0.01),
            1e-15,
        );
        close3(t.normal, -DVec3::Y, 1e-15);
        close(t.overlap_m, 0.002, 1e-15);
    }

    #[test]
    fn finds_studs_across_the_seam() {
        let roll = studded(false);
        let p = roll.studs().unwrap().clone();
        let row = 6;
        let y = p.row_y_m(row);
        // At −3°, halfway between stud 59 (354°) and stud 0 (0°), 5 mm above the base.
        let theta = -3f64.to_radians();
        let v = all_touches(&roll, radial(theta) * 0.505 + DVec3::Y * y, 0.018);
        let elements: Vec<u32> = v.iter().map(|t| t.element).collect();
        assert_eq!(elements, vec![0, p.element(row, 0), p.element(row, 59)]);
        // Side distance: the centre is 0.505 sin 3° from either stud's axis plane.
        let expected = 0.018 - (0.505 * 3f64.to_radians().sin() - 0.01);
        close(v[1].overlap_m, expected, 1e-15);
        close(v[2].overlap_m, expected, 1e-15);
        close3(v[1].normal, -tangential(0.0), 1e-15);
        close3(v[2].normal, tangential(p.angle_rad(row, 59)), 1e-15);
        // Across atan2's branch cut: at 183° (atan2 gives −177°), between studs 30 and 31.
        let theta = 183f64.to_radians();
        let v = all_touches(&roll, radial(theta) * 0.505 + DVec3::Y * y, 0.018);
        let elements: Vec<u32> = v.iter().map(|t| t.element).collect();
        assert_eq!(elements, vec![0, p.element(row, 30), p.element(row, 31)]);
        close(v[1].overlap_m, expected, 1e-14);
        close(v[2].overlap_m, expected, 1e-14);
        // A staggered odd row has studs at 357° (k = 59) and 3° (k = 0): a sphere at 0°.
        let staggered = studded(true);
        let row = 7;
        let y = p.row_y_m(row);
        let v = all_touches(&staggered, radial(0.0) * 0.505 + DVec3::Y * y, 0.018);
        let elements: Vec<u32> = v.iter().map(|t| t.element).collect();
        assert_eq!(elements, vec![0, p.element(row, 0), p.element(row, 59)]);
        close(v[1].overlap_m, expected, 1e-15);
        close(v[2].overlap_m, expected, 1e-15);
    }

    #[test]
    fn finds_studs_across_rows() {
        let roll = studded(false);
        let p = roll.studs().unwrap().clone();
        let k = 20;
        let theta = p.angle_rad(4, k);
        // Halfway between rows 4 and 5: 15 mm from either side.
        let y = 0.5 * (p.row_y_m(4) + p.row_y_m(5));
        let v = all_touches(&roll, radial(theta) * 0.505 + DVec3::Y * y, 0.018);
        let elements: Vec<u32> = v.iter().map(|t| t.element).collect();
        assert_eq!(elements, vec![0, p.element(4, k), p.element(5, k)]);
        close(v[1].overlap_m, 0.003, 1e-15);
        close(v[2].overlap_m, 0.003, 1e-15);
        // The centre's 1e-17 m round-off off the stud's plane, over a 25 mm offset.
        close3(v[1].normal, DVec3::Y, 1e-13);
        close3(v[2].normal, -DVec3::Y, 1e-13);
    }

    #[test]
    fn stagger_shifts_odd_rows() {
        let roll = studded(true);
        let p = roll.studs().unwrap().clone();
        let step = 6f64.to_radians();
        close(p.angle_rad(4, 10), 10.0 * step, 1e-15);
        close(p.angle_rad(5, 10), 10.5 * step, 1e-15);
        // Above 60° on row 5 there is no stud (they stand at 57° and 63°): only the base.
        let y = p.row_y_m(5);
        let t = one_touch(&roll, radial(10.0 * step) * 0.506 + DVec3::Y * y, 0.007);
        assert_eq!(t.element, 0);
        // Above 63° on row 5 the stud is there.
        let t = one_touch(&roll, radial(10.5 * step) * 0.514 + DVec3::Y * y, 0.005);
        assert_eq!(t.element, p.element(5, 10));
        // The unstaggered roll has it at 60° instead.
        let plain = studded(false);
        let t = one_touch(&plain, radial(10.0 * step) * 0.514 + DVec3::Y * y, 0.005);
        assert_eq!(t.element, p.element(5, 10));
        // Halfway between rows 4 and 5, at the azimuth of stud (5, 10): 15 mm from its side;
        // row 4's studs at 60° and 66° are √(0.505² sin² 3° + 0.025²) − 0.01 = 26 mm away.
        let yb = y - 0.025;
        let v = all_touches(&roll, radial(10.5 * step) * 0.505 + DVec3::Y * yb, 0.018);
        let elements: Vec<u32> = v.iter().map(|t| t.element).collect();
        assert_eq!(elements, vec![0, p.element(5, 10)]);
        close(v[1].overlap_m, 0.003, 1e-15);
        close3(v[1].normal, -DVec3::Y, 1e-13);
    }

    /// All stud touches found by checking every stud, for comparison with the search.
    fn brute_force(roll: &Roll, centre: DVec3, radius_m: f64) -> Vec<WallTouch> {
        let mut v = Vec::new();
        let mut base = Touches::new();
        let plain = Roll {
            studs: None,
            ..roll.clone()
        };
        plain.touches(centre, radius_m, &mut base);
        v.extend_from_slice(base.as_slice());
        let s = roll.studs.as_ref().unwrap();
        for row in 0..s.pattern.n_rows as usize {
            for k in 0..s.pattern.n_around as usize {
                v.extend(s.stud_touch(row, k, centre, radius_m));
            }
        }
        v
    }

    #[test]
    fn stud_search_matches_brute_force() {
        let mut rng = SplitMix64::new(99);
        let rolls = [
            studded(true),
            studded(false),
            // Few large studs on a tapered roll: wide angular reach, n < 3 per row.
            Roll::new(&[(-0.4, 0.3), (0.4, 0.25)])
                .unwrap()
                .with_studs(StudPattern::new(0.1, 0.05, 2, 0.12, true, -0.3, 6).unwrap())
                .unwrap(),
            Roll::cylinder(0.3, -0.2, 0.2)
                .unwrap()
                .with_studs(StudPattern::new(0.05, 0.03, 5, 0.0, false, 0.0, 1).unwrap())
                .unwrap(),
        ];
        let mut touched = 0;
        for roll in &rolls {
            let env = roll.envelope_radius_m();
            for _ in 0..20_000 {
                let theta = rng.uniform(-PI, PI);
                let rho = rng.uniform(0.6 * env, 1.1 * env);
                let y = rng.uniform(-0.45, 0.45);
                let radius = rng.uniform(0.001, 0.04);
                let centre = radial(theta) * rho + DVec3::Y * y;
                let found = all_touches(roll, centre, radius);
                let mut expected = brute_force(roll, centre, radius);
                expected.sort_by(|a, b| b.overlap_m.total_cmp(&a.overlap_m));
                expected.truncate(MAX_TOUCHES);
                expected.sort_by_key(|t| t.element);
                assert_eq!(found, expected, "centre {centre}, radius {radius}");
                touched += usize::from(found.len() > 1);
            }
        }
        assert!(touched > 1000, "only {touched} multi-touch samples");
    }

    const MAX_TOUCHES: usize = super::super::MAX_TOUCHES_PER_WALL;

    #[test]
    fn bound_is_below_true_distance_and_rotation_invariant() {
        let mut rng = SplitMix64::new(1234);
        let rolls = [cylinder(), worn(), studded(true)];
        for roll in &rolls {
            for _ in 0..20_000 {
                let p = DVec3::new(
                    rng.uniform(-0.7, 0.7),
                    rng.uniform(-0.7, 0.7),
                    rng.uniform(-0.7, 0.7),
                );
                let bound = roll.distance_bound(p);
                // True distance: base surface and every stud, each exactly.
                let rho = p.x.hypot(p.z);
                let base = roll.closest_2d(DVec2::new(rho, p.y)).signed_m;
                let mut distance = base;
                if let Some(s) = &roll.studs {
                    for row in 0..s.pattern.n_rows as usize {
                        for k in 0..s.pattern.n_around as usize {
                            // A huge radius turns the touch into a distance.
                            if let Some(t) = s.stud_touch(row, k, p, 10.0) {
                                distance = distance.min(10.0 - t.overlap_m);
                            }
                        }
                    }
                }
                // Inside a stud any bound ≤ 0 will do; inside the base it is the exact depth.
                assert!(
                    bound <= distance.max(0.0) + 1e-14,
                    "at {p}: {bound} > {distance}"
                );
                if base < 0.0 {
                    assert!(bound <= base + 1e-14, "at {p}: {bound} > {base}");
                }
                let angle = rng.uniform(0.0, TAU);
                let rotated = DQuat::from_rotation_y(angle) * p;
                close(roll.distance_bound(rotated), bound, 1e-14);
            }
        }
    }

    #[test]
    fn envelope_radius() {
        let roll = studded(false);
        close(roll.envelope_radius_m(), 0.51f64.hypot(0.01), 1e-15);
        close(cylinder().envelope_radius_m(), 0.5, 1e-15);
        // No stud point is farther from the axis.
        let s = roll.studs.as_ref().unwrap();
        let mut rng = SplitMix64::new(8);
        for _ in 0..10_000 {
            let p = DVec3::new(
                rng.uniform(-0.6, 0.6),
                rng.uniform(-0.4, 0.4),
                rng.uniform(-0.6, 0.6),
            );
            let rho = p.x.hypot(p.z);
            if rho > roll.envelope_radius_m() {
                let mut out = Touches::new();
                s.touches(p, rho, 1e-9, &mut out);
                assert!(out.is_empty());
            }
        }
    }

    #[test]
    fn area_fraction_lattice() {
        // A = π·1e-4 m², cell √(A / 0.1) = 56.05 mm → 56 around; pitch A / (0.1 · π/56) = 56 mm;
        // ⌊(1 − 0.02) / 0.056⌋ + 1 = 18 rows, centred: first at −8.5 · 0.056 = −0.476 m.
        let p = StudPattern::from_area_fraction(0.5, 1.0, 0.02, 0.01, 0.1).unwrap();
        assert_eq!(p.n_around(), 56);
        close(p.axial_pitch_m(), 0.056, 1e-15);
        assert_eq!(p.n_rows(), 18);
        close(p.first_row_y_m(), -0.476, 1e-15);
        assert!(!p.staggered());
        let cell_m2 = TAU * 0.5 / 56.0 * p.axial_pitch_m();
        close(PI * 1e-4 / cell_m2, 0.1, 1e-14);
        assert!(Roll::cylinder(0.5, -0.5, 0.5)
            .unwrap()
            .with_studs(p)
            .is_ok());
        assert!(StudPattern::from_area_fraction(0.5, 1.0, 0.02, 0.01, 0.9).is_err());
        assert!(StudPattern::from_area_fraction(0.5, 1.0, 0.02, 0.01, 0.0).is_err());
    }

    #[test]
    fn rejects_bad_rolls_and_studs() {
        assert!(Roll::new(&[(0.0, 0.5)]).is_err());
        assert!(Roll::new(&[(0.0, 0.5), (0.0, 0.5)]).is_err());
        assert!(Roll::new(&[(0.0, 0.5), (1.0, 0.0)]).is_err());
        assert!(Roll::new(&[(0.0, 0.5), (f64::NAN, 0.5)]).is_err());
        assert!(Roll::cylinder(0.5, 1.0, -1.0).is_err());
        // Aligned rows closer than a diameter.
        assert!(StudPattern::new(0.02, 0.01, 60, 0.019, false, 0.0, 3).is_err());
        // Staggered rows may be closer, if far enough apart around the roll.
        let close_rows = StudPattern::new(0.02, 0.01, 60, 0.012, true, -0.3, 20).unwrap();
        assert!(cylinder().with_studs(close_rows).is_ok());
        let too_close = StudPattern::new(0.02, 0.01, 100, 0.012, true, -0.3, 20).unwrap();
        assert!(cylinder().with_studs(too_close).is_err());
        // Too many around: 2 · 0.4999 · sin(π/160) = 19.6 mm < 20 mm.
        let crowded = StudPattern::new(0.02, 0.01, 160, 0.05, false, 0.0, 1).unwrap();
        assert!(cylinder().with_studs(crowded).is_err());
        // Rows running off the roll.
        let long = StudPattern::new(0.02, 0.01, 60, 0.05, false, -0.35, 16).unwrap();
        assert!(cylinder().with_studs(long).is_err());
        assert!(StudPattern::new(0.0, 0.01, 60, 0.05, false, 0.0, 1).is_err());
        assert!(StudPattern::new(0.02, -0.01, 60, 0.05, false, 0.0, 1).is_err());
        assert!(StudPattern::new(0.02, 0.01, 0, 0.05, false, 0.0, 1).is_err());
        assert!(StudPattern::new(0.02, 0.01, 60, 0.05, false, 0.0, 0).is_err());
    }
}
