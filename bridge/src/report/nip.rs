//! The bed in the nip: its solid fraction in horizontal bands from below the gap to high above
//! it, averaged over the particle snapshots of the steady window.
//!
//! The bed passes the gap at about the roll speed U, so its solid fraction φ there sets the
//! throughput between the rolls, Q = φ ρ U A_free; how far φ rises above the feed's packing
//! shows how much the rolls compact the bed. [`implied_gap_fill`] gives the φ that the measured
//! throughput implies at the gap, as a check on the snapshots' figure.
//!
//! - **Free volume** of a band: what lies between the two rolls' base surfaces (below the studs)
//!   over the roll length, less the studs' share (their area fraction) of the two stud layers.
//! - **Solid volume**: every particle whose centre lies between the bases within the roll length
//!   adds the exact volume of its sphere between the band's planes.
//! - **Core and pockets**: the same split by where a particle's centre lies, between the stud
//!   tips (the core, through which a flake would pass) or in either roll's stud layer (the
//!   pockets between the studs, where an autogenous layer would sit). A particle counts wholly
//!   where its centre is, so a pellet that straddles the tips' circle counts on one side.
//! - Rolls without wear only: a worn roll's base is not a circle.

use std::path::Path;

use crate::record::ParticleSnapshot;
use crate::scene::Scene;

/// Height of a band, m.
pub const BAND_HEIGHT_M: f64 = 0.01;
/// Bands below the one centred at the gap.
pub const BANDS_BELOW_THE_GAP: usize = 4;
/// Number of bands: from 45 mm below the gap to 165 mm above it.
pub const BANDS: usize = 21;

/// Simpson intervals per band for its free volume.
const SIMPSON_INTERVALS: usize = 16;

/// What the solid fraction needs to know of the rolls (SI).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NipGeometry {
    /// Roll radius R to the stud tips, m.
    pub roll_radius_m: f64,
    /// Stud height, m (0 for smooth rolls).
    pub stud_height_m: f64,
    /// Fraction of the roll surface that the studs cover (1 − the autogenous area fraction).
    pub stud_cover_fraction: f64,
    /// Gap g0 at the floating roll's scene position, m: the fixed roll's centre is at
    /// x = −(R + g0/2), the floating roll's at R + g0/2 + (g − g0) for the gap g.
    pub initial_gap_m: f64,
    /// Length simulated (the slice width in a periodic slice), m; particles count within
    /// |y| ≤ length/2.
    pub length_m: f64,
}

/// Half a chord of a circle of radius `r_m` at height `z_m`, m (0 beyond the circle).
fn half_chord_m(r_m: f64, z_m: f64) -> f64 {
    (r_m * r_m - z_m * z_m).max(0.0).sqrt()
}

impl NipGeometry {
    /// Radius of the rolls' base surface, below the studs, m.
    fn base_radius_m(&self) -> f64 {
        self.roll_radius_m - self.stud_height_m
    }

    /// x of the fixed roll's surface of radius `radius_m` (its base or its stud tips' circle)
    /// at height `z_m`, m.
    fn fixed_x_m(&self, radius_m: f64, z_m: f64) -> f64 {
        -(self.roll_radius_m + 0.5 * self.initial_gap_m) + half_chord_m(radius_m, z_m)
    }

    /// x of the floating roll's surface of radius `radius_m` at height `z_m` when the gap is
    /// `gap_m`, m.
    fn floating_x_m(&self, radius_m: f64, gap_m: f64, z_m: f64) -> f64 {
        self.roll_radius_m + gap_m - 0.5 * self.initial_gap_m - half_chord_m(radius_m, z_m)
    }

    /// x of the fixed roll's base surface at height `z_m`, m.
    fn fixed_base_x_m(&self, z_m: f64) -> f64 {
        self.fixed_x_m(self.base_radius_m(), z_m)
    }

    /// x of the floating roll's base surface at height `z_m` when the gap is `gap_m`, m.
    fn floating_base_x_m(&self, gap_m: f64, z_m: f64) -> f64 {
        self.floating_x_m(self.base_radius_m(), gap_m, z_m)
    }

    /// Width between the stud tips' circles at height `z_m` for the gap `gap_m` (the core), m.
    pub fn core_width_m(&self, gap_m: f64, z_m: f64) -> f64 {
        self.floating_x_m(self.roll_radius_m, gap_m, z_m) - self.fixed_x_m(self.roll_radius_m, z_m)
    }

    /// Width of the two stud layers at height `z_m` less the studs' share (the pockets), m.
    pub fn pocket_width_m(&self, z_m: f64) -> f64 {
        let stud_layer =
            half_chord_m(self.roll_radius_m, z_m) - half_chord_m(self.base_radius_m(), z_m);
        2.0 * (1.0 - self.stud_cover_fraction) * stud_layer
    }

    /// Width between the rolls at height `z_m` for the gap `gap_m` that particles may fill: from
    /// base to base, less the studs' share of the two stud layers (the core and the pockets), m.
    pub fn free_width_m(&self, gap_m: f64, z_m: f64) -> f64 {
        self.core_width_m(gap_m, z_m) + self.pocket_width_m(z_m)
    }

    /// Integral of `width_m(z)` over the heights `z_lo_m` to `z_hi_m`, times the length, m³.
    fn volume_m3(&self, width_m: impl Fn(f64) -> f64, z_lo_m: f64, z_hi_m: f64) -> f64 {
        let n = SIMPSON_INTERVALS;
        let h = (z_hi_m - z_lo_m) / n as f64;
        let sum: f64 = (0..=n)
            .map(|i| {
                let weight = if i == 0 || i == n {
                    1.0
                } else if i % 2 == 1 {
                    4.0
                } else {
                    2.0
                };
                weight * width_m(z_lo_m + i as f64 * h)
            })
            .sum();
        self.length_m * sum * h / 3.0
    }

    /// Where a particle centred at `c` lies for the gap `gap_m`: `None` outside the rolls'
    /// bases or beyond the roll length.
    fn layer(&self, gap_m: f64, c: [f64; 3]) -> Option<Layer> {
        let [x, y, z] = c;
        if y.abs() > 0.5 * self.length_m
            || x <= self.fixed_base_x_m(z)
            || x >= self.floating_base_x_m(gap_m, z)
        {
            return None;
        }
        Some(
            if x > self.fixed_x_m(self.roll_radius_m, z)
                && x < self.floating_x_m(self.roll_radius_m, gap_m, z)
            {
                Layer::Core
            } else {
                Layer::Pockets
            },
        )
    }
}

/// The part of the space between the rolls' bases a particle's centre lies in.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Layer {
    /// Between the stud tips' circles.
    Core,
    /// In either roll's stud layer.
    Pockets,
}

/// Volume of the sphere of radius `r_m` centred at height `zc_m` between the planes `z_lo_m` and
/// `z_hi_m` (`z_lo_m` ≤ `z_hi_m`), m³: π ∫ (r² − u²) du over the part of [−r, r] between them.
pub fn sphere_volume_between_m3(zc_m: f64, r_m: f64, z_lo_m: f64, z_hi_m: f64) -> f64 {
    let u_lo = (z_lo_m - zc_m).clamp(-r_m, r_m);
    let u_hi = (z_hi_m - zc_m).clamp(-r_m, r_m);
    let primitive = |u: f64| r_m * r_m * u - u * u * u / 3.0;
    std::f64::consts::PI * (primitive(u_hi) - primitive(u_lo))
}

/// The bed's solid fraction per band.
#[derive(Clone, Debug, PartialEq)]
pub struct NipProfile {
    /// Height of each band's centre above the gap, m.
    pub band_centres_m: Vec<f64>,
    /// Solid volume over free volume per band, summed over the snapshots.
    pub solid_fraction: Vec<f64>,
    /// The same of the core alone (between the stud tips).
    pub core_solid_fraction: Vec<f64>,
    /// The same of the pockets alone (the stud layers less the studs); 0 for smooth rolls.
    pub pocket_solid_fraction: Vec<f64>,
    /// Snapshots averaged.
    pub snapshots: usize,
}

impl NipProfile {
    /// The solid fraction of the band centred at the gap.
    pub fn at_gap(&self) -> f64 {
        self.solid_fraction[BANDS_BELOW_THE_GAP]
    }
}

/// The solid fraction of the bed per band over `snapshots`, each with the working gap at its
/// time (m).
pub fn nip_profile(geometry: &NipGeometry, snapshots: &[(f64, &ParticleSnapshot)]) -> NipProfile {
    let band_centres_m: Vec<f64> = (0..BANDS)
        .map(|k| (k as f64 - BANDS_BELOW_THE_GAP as f64) * BAND_HEIGHT_M)
        .collect();
    let bottom_m = band_centres_m[0] - 0.5 * BAND_HEIGHT_M;
    // Solid and free volumes per band, of the core and of the pockets.
    let mut core_m3 = [(0.0, 0.0); BANDS];
    let mut pockets_m3 = [(0.0, 0.0); BANDS];
    for &(gap_m, snapshot) in snapshots {
        for (k, &zc) in band_centres_m.iter().enumerate() {
            let (lo, hi) = (zc - 0.5 * BAND_HEIGHT_M, zc + 0.5 * BAND_HEIGHT_M);
            core_m3[k].1 += geometry.volume_m3(|z| geometry.core_width_m(gap_m, z), lo, hi);
            pockets_m3[k].1 += geometry.volume_m3(|z| geometry.pocket_width_m(z), lo, hi);
        }
        for (&c, &r) in snapshot.centres_m.iter().zip(&snapshot.radii_m) {
            let solid_m3 = match geometry.layer(gap_m, c) {
                Some(Layer::Core) => &mut core_m3,
                Some(Layer::Pockets) => &mut pockets_m3,
                None => continue,
            };
            let z = c[2];
            let first = ((z - r - bottom_m) / BAND_HEIGHT_M).floor().max(0.0) as usize;
            let last = ((z + r - bottom_m) / BAND_HEIGHT_M).floor();
            if last < 0.0 {
                continue;
            }
            let last = (last as usize).min(BANDS - 1);
            for (k, band) in solid_m3.iter_mut().enumerate().take(last + 1).skip(first) {
                let lo = bottom_m + k as f64 * BAND_HEIGHT_M;
                band.0 += sphere_volume_between_m3(z, r, lo, lo + BAND_HEIGHT_M);
            }
        }
    }
    let fraction = |(solid, free): (f64, f64)| if free > 0.0 { solid / free } else { 0.0 };
    NipProfile {
        band_centres_m,
        solid_fraction: core_m3
            .iter()
            .zip(&pockets_m3)
            .map(|(c, p)| fraction((c.0 + p.0, c.1 + p.1)))
            .collect(),
        core_solid_fraction: core_m3.iter().copied().map(fraction).collect(),
        pocket_solid_fraction: pockets_m3.iter().copied().map(fraction).collect(),
        snapshots: snapshots.len(),
    }
}

/// The solid fraction that a throughput between the rolls `throughput_kg_per_s` implies at the
/// gap `gap_m` if the bed passes it at the roll speed `speed_m_per_s`: Q / (ρ U L w_free(0)).
pub fn implied_gap_fill(
    geometry: &NipGeometry,
    density_kg_per_m3: f64,
    speed_m_per_s: f64,
    gap_m: f64,
    throughput_kg_per_s: f64,
) -> f64 {
    throughput_kg_per_s
        / (density_kg_per_m3
            * speed_m_per_s
            * geometry.length_m
            * geometry.free_width_m(gap_m, 0.0))
}

/// The geometry and the feed's particle density (kg/m³) of the machine scene `scene_text` (as
/// recorded with the run, named `scene_name` in errors), for the simulated length `length_m`;
/// `Err` says why the nip cannot be measured.
pub fn geometry_from_scene(
    scene_text: &str,
    scene_name: &str,
    length_m: f64,
) -> Result<(NipGeometry, f64), String> {
    let scene = Scene::parse(scene_text, Path::new(scene_name)).map_err(|e| e.to_string())?;
    let Some(machine) = &scene.file.machine else {
        return Err(format!("the scene {scene_name} has no [machine]"));
    };
    let rolls = &machine.rolls;
    if rolls.wear.is_some() {
        return Err("the rolls are worn: the nip is measured for unworn rolls only".into());
    }
    let (stud_height_m, stud_cover_fraction) = rolls.studs.as_ref().map_or((0.0, 0.0), |s| {
        (s.height_mm * 1e-3, 1.0 - s.autogenous_area_fraction)
    });
    let density = scene
        .file
        .materials
        .iter()
        .find(|m| m.name == machine.feed.material)
        .map(|m| m.density_kg_per_m3)
        .ok_or_else(|| {
            format!(
                "the feed's material {:?} is not among the scene's materials",
                machine.feed.material
            )
        })?;
    Ok((
        NipGeometry {
            roll_radius_m: 0.5e-3 * rolls.diameter_mm,
            stud_height_m,
            stud_cover_fraction,
            initial_gap_m: rolls.initial_gap_mm * 1e-3,
            length_m,
        },
        density,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The pilot's studded rolls (docs/physics.md §5) on a 2 mm slice, run at a 6 mm gap.
    fn pilot() -> NipGeometry {
        NipGeometry {
            roll_radius_m: 0.5,
            stud_height_m: 0.005,
            stud_cover_fraction: 0.35,
            initial_gap_m: 0.005,
            length_m: 0.002,
        }
    }

    #[test]
    fn a_sphere_cut_into_bands_keeps_its_volume() {
        let (zc, r) = (0.0123, 0.004);
        let whole = hpgr_dem::sphere_volume_m3(2.0 * r);
        let cuts = [-1.0, 0.005, 0.01, 0.013, 0.0161, 1.0];
        let sum: f64 = cuts
            .windows(2)
            .map(|w| sphere_volume_between_m3(zc, r, w[0], w[1]))
            .sum();
        assert!((sum - whole).abs() < 1e-12 * whole, "{sum} vs {whole}");
        // Half a sphere above its centre.
        let half = sphere_volume_between_m3(zc, r, zc, 1.0);
        assert!((half - 0.5 * whole).abs() < 1e-12 * whole);
    }

    #[test]
    fn the_free_width_at_the_gap_is_the_gap_and_the_pockets() {
        let g = pilot();
        // g + 2 h (1 − cover) at the gap.
        let expected = 0.006 + 2.0 * 0.005 * 0.65;
        assert!((g.free_width_m(0.006, 0.0) - expected).abs() < 1e-15);
        // 100 mm up, between the base circles: g + 2 (R − √(Rb² − z²)), less the studs' share
        // of the layers √(R² − z²) − √(Rb² − z²).
        let (z, r, rb) = (0.1_f64, 0.5_f64, 0.495_f64);
        let base = 0.006 + 2.0 * (r - (rb * rb - z * z).sqrt());
        let layer = (r * r - z * z).sqrt() - (rb * rb - z * z).sqrt();
        assert!((g.free_width_m(0.006, z) - (base - 0.7 * layer)).abs() < 1e-15);
        // The core is between the tips' circles, the pockets the rest.
        let core = 0.006 + 2.0 * (r - (r * r - z * z).sqrt());
        assert!((g.core_width_m(0.006, z) - core).abs() < 1e-15);
        assert!((g.pocket_width_m(z) - 1.3 * layer).abs() < 1e-15);
    }

    /// Spheres of radius a/2 on a cubic lattice of pitch a over everything between the rolls'
    /// bases fill π/6 of that volume; of the free volume (the studs' share taken out) they fill
    /// π/6 × (volume between the bases) / (free volume). Each row holds a whole number of
    /// spheres, its pitch stretched to the width, which leaves an error of at most a/(2 × the
    /// width): 0.8 % at the gap.
    #[test]
    fn a_cubic_lattice_between_the_rolls_fills_pi_over_6() {
        let g = pilot();
        let gap = 0.006;
        let a = 0.25e-3;
        let mut centres = Vec::new();
        let nz = ((0.08 - -0.03) / a) as i64;
        for iz in 0..nz {
            let z = -0.03 + (iz as f64 + 0.5) * a;
            let (x0, x1) = (g.fixed_base_x_m(z), g.floating_base_x_m(gap, z));
            let nx = ((x1 - x0) / a).round() as i64;
            let pitch = (x1 - x0) / nx as f64;
            for ix in 0..nx {
                for iy in 0..(g.length_m / a).round() as i64 {
                    let y = -0.5 * g.length_m + (iy as f64 + 0.5) * a;
                    centres.push([x0 + (ix as f64 + 0.5) * pitch, y, z]);
                }
            }
        }
        let radii = vec![0.5 * a; centres.len()];
        let snapshot = ParticleSnapshot {
            time_ns: 0,
            centres_m: centres,
            radii_m: radii,
        };
        let profile = nip_profile(&g, &[(gap, &snapshot), (gap, &snapshot)]);
        assert_eq!(profile.snapshots, 2);
        for (k, &zc) in profile.band_centres_m.iter().enumerate() {
            // Bands wholly inside the lattice (which spans −30 to 80 mm).
            if zc - 0.005 < -0.03 + a || zc + 0.005 > 0.08 - a {
                continue;
            }
            // The band's volumes by a midpoint sum of the closed forms.
            let (mut between_bases, mut free) = (0.0, 0.0);
            for i in 0..1000 {
                let z = zc - 0.005 + (i as f64 + 0.5) * 1e-5;
                let base = gap + 2.0 * (0.5 - (0.495f64.powi(2) - z * z).sqrt());
                let layer = (0.25 - z * z).sqrt() - (0.495f64.powi(2) - z * z).sqrt();
                between_bases += base;
                free += base - 0.7 * layer;
            }
            let expected = std::f64::consts::PI / 6.0 * between_bases / free;
            let phi = profile.solid_fraction[k];
            assert!(
                (phi / expected - 1.0).abs() < 0.01,
                "band at {zc}: {phi} against {expected}"
            );
            // The core is all free, the pockets are 65 % of their layers: the lattice fills
            // π/6 of the one and π/6 / 0.65 of the other.
            let core = profile.core_solid_fraction[k];
            let pockets = profile.pocket_solid_fraction[k];
            let pi_6 = std::f64::consts::PI / 6.0;
            assert!((core / pi_6 - 1.0).abs() < 0.01, "core at {zc}: {core}");
            assert!(
                (pockets * 0.65 / pi_6 - 1.0).abs() < 0.02,
                "pockets at {zc}: {pockets}"
            );
        }
        // Nothing above the lattice.
        assert_eq!(*profile.solid_fraction.last().unwrap(), 0.0);
    }

    #[test]
    fn the_throughput_implies_the_fill_it_was_made_with() {
        let g = pilot();
        let (rho, u, gap, phi) = (3011.0, 0.5, 0.0062, 0.7);
        let q = phi * rho * u * g.length_m * g.free_width_m(gap, 0.0);
        assert!((implied_gap_fill(&g, rho, u, gap, q) - phi).abs() < 1e-14);
    }
}
