//! Multi-level cell grid for the neighbour search.
//!
//! Particles are sorted into size levels (level 0 holds the largest: radii in (r_max/2, r_max],
//! level 1 in (r_max/4, r_max/2] …); each level has its own grid with cells as wide as its
//! largest contact reach. A particle searches its own level and the coarser ones, so a pair is
//! found once, from its smaller particle, and a wide size range (breakage fragments beside feed
//! particles) costs no more than a narrow one.

use glam::DVec3;

use super::Periodic;

/// Most size levels (a radius ratio of 2^(levels−1) within the finest level is still exact).
pub const MAX_LEVELS: usize = 6;

/// One size level: a uniform grid holding that level's particles.
#[derive(Clone, Debug, Default)]
struct Level {
    /// Largest radius in the level, m.
    radius_max_m: f64,
    /// Cell edge, m (per axis: the periodic axis may stretch it to divide the period).
    cell_m: DVec3,
    origin_m: DVec3,
    dims: [usize; 3],
    /// CSR: the particles of cell c are `members[cell_start[c]..cell_start[c + 1]]`, by slot.
    cell_start: Vec<u32>,
    members: Vec<u32>,
}

impl Level {
    #[inline]
    fn cell_coords(&self, p: DVec3) -> [isize; 3] {
        let r = (p - self.origin_m) / self.cell_m;
        let mut c = [
            r.x.floor() as isize,
            r.y.floor() as isize,
            r.z.floor() as isize,
        ];
        for (k, ck) in c.iter_mut().enumerate() {
            *ck = (*ck).clamp(0, self.dims[k] as isize - 1);
        }
        c
    }

    #[inline]
    fn cell_index(&self, c: [usize; 3]) -> usize {
        (c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]
    }
}

/// The grids of all size levels, built from the particle positions at a neighbour rebuild.
#[derive(Clone, Debug, Default)]
pub struct MultiGrid {
    levels: Vec<Level>,
    /// Size level of each particle slot.
    level_of: Vec<u8>,
    periodic: Option<Periodic>,
    skin_m: f64,
}

impl MultiGrid {
    /// Builds the grids. `positions_m` must already be wrapped into the periodic range.
    pub fn build(
        positions_m: &[DVec3],
        radii_m: &[f64],
        skin_m: f64,
        periodic: Option<Periodic>,
    ) -> Self {
        let n = positions_m.len();
        let r_max = radii_m.iter().copied().fold(0.0, f64::max);
        let mut grid = MultiGrid {
            levels: Vec::new(),
            level_of: vec![0; n],
            periodic,
            skin_m,
        };
        if n == 0 {
            return grid;
        }
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        for p in positions_m {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        let mut radius_max = [0.0f64; MAX_LEVELS];
        let mut counts = [0usize; MAX_LEVELS];
        for (i, &r) in radii_m.iter().enumerate() {
            let l = ((r_max / r).log2().floor().max(0.0) as usize).min(MAX_LEVELS - 1);
            grid.level_of[i] = l as u8;
            radius_max[l] = radius_max[l].max(r);
            counts[l] += 1;
        }
        let used_levels = (0..MAX_LEVELS).rev().find(|&l| counts[l] > 0).unwrap_or(0) + 1;
        for l in 0..used_levels {
            let reach = 2.0 * radius_max[l] + skin_m;
            let mut cell = DVec3::splat(reach.max(1e-12));
            let extent = (hi - lo).max(DVec3::splat(0.0));
            let mut origin = lo;
            // Keep the cell count proportional to the particle count: sparse scenes get wider cells.
            let budget = (4 * counts[l] + 64) as f64;
            loop {
                let cells = ((extent / cell).floor() + DVec3::ONE).element_product();
                if cells <= budget {
                    break;
                }
                cell *= 1.26;
            }
            let mut dims = [0usize; 3];
            for k in 0..3 {
                dims[k] = ((extent[k] / cell[k]).floor() as usize + 1).max(1);
            }
            if let Some(pb) = periodic {
                let a = pb.axis;
                let length = pb.length_m();
                let d = ((length / cell[a]).floor() as usize).max(1);
                dims[a] = d;
                cell[a] = length / d as f64;
                origin[a] = pb.lo_m;
            }
            grid.levels.push(Level {
                radius_max_m: radius_max[l],
                cell_m: cell,
                origin_m: origin,
                dims,
                ..Level::default()
            });
        }
        // Counting sort of each level's particles into cells, in slot order (deterministic).
        let mut cell_of = vec![0u32; n];
        for level_index in 0..grid.levels.len() {
            let level = &grid.levels[level_index];
            let total = level.dims[0] * level.dims[1] * level.dims[2];
            let mut start = vec![0u32; total + 1];
            for i in 0..n {
                if grid.level_of[i] as usize == level_index {
                    let c = level.cell_coords(positions_m[i]);
                    let idx = level.cell_index([c[0] as usize, c[1] as usize, c[2] as usize]);
                    cell_of[i] = idx as u32;
                    start[idx + 1] += 1;
                }
            }
            for c in 0..total {
                start[c + 1] += start[c];
            }
            let mut fill = start.clone();
            let mut members = vec![0u32; start[total] as usize];
            for i in 0..n {
                if grid.level_of[i] as usize == level_index {
                    let c = cell_of[i] as usize;
                    members[fill[c] as usize] = i as u32;
                    fill[c] += 1;
                }
            }
            let level = &mut grid.levels[level_index];
            level.cell_start = start;
            level.members = members;
        }
        grid
    }

    /// Calls `visit(q)` for every particle `q` that particle `p` must test for a contact, each
    /// pair once over all `p`: its own level's particles with a higher slot and every particle of
    /// a coarser level, in the cells within reach.
    #[inline]
    pub fn for_each_candidate(
        &self,
        p: usize,
        position_m: DVec3,
        radius_m: f64,
        mut visit: impl FnMut(usize),
    ) {
        let own = self.level_of[p] as usize;
        for (level_index, level) in self.levels.iter().enumerate().take(own + 1) {
            if level.members.is_empty() {
                continue;
            }
            let reach = radius_m + level.radius_max_m + self.skin_m;
            let c = level.cell_coords(position_m);
            let mut range = [(0isize, 0isize); 3];
            for k in 0..3 {
                let n_cells = (reach / level.cell_m[k]).ceil() as isize;
                let periodic_here = self.periodic.is_some_and(|pb| pb.axis == k);
                let d = level.dims[k] as isize;
                range[k] = if periodic_here && 2 * n_cells + 1 >= d {
                    // The reach spans the whole period: visit each cell once.
                    (0, d - 1)
                } else if periodic_here {
                    (c[k] - n_cells, c[k] + n_cells)
                } else {
                    ((c[k] - n_cells).max(0), (c[k] + n_cells).min(d - 1))
                };
            }
            for cz in range[2].0..=range[2].1 {
                let z = wrap_index(cz, level.dims[2]);
                for cy in range[1].0..=range[1].1 {
                    let y = wrap_index(cy, level.dims[1]);
                    for cx in range[0].0..=range[0].1 {
                        let x = wrap_index(cx, level.dims[0]);
                        let cell = level.cell_index([x, y, z]);
                        let members = &level.members
                            [level.cell_start[cell] as usize..level.cell_start[cell + 1] as usize];
                        for &q in members {
                            let q = q as usize;
                            if level_index != own || q > p {
                                visit(q);
                            }
                        }
                    }
                }
            }
        }
    }

    /// Morton (Z-order) index of the level-0 cell holding `position_m`: the key of the spatial
    /// re-sort. Z-order keeps neighbours close in slot order in all three directions, so most
    /// pairs fall inside one force chunk.
    pub fn sort_key(&self, position_m: DVec3) -> u64 {
        match self.levels.first() {
            Some(level) => {
                let c = level.cell_coords(position_m);
                spread_bits(c[0] as u64)
                    | spread_bits(c[1] as u64) << 1
                    | spread_bits(c[2] as u64) << 2
            }
            None => 0,
        }
    }
}

/// The low 21 bits of `v` spread to every third bit.
fn spread_bits(v: u64) -> u64 {
    let mut x = v & 0x1f_ffff;
    x = (x | x << 32) & 0x1f00000000ffff;
    x = (x | x << 16) & 0x1f0000ff0000ff;
    x = (x | x << 8) & 0x100f00f00f00f00f;
    x = (x | x << 4) & 0x10c30c30c30c30c3;
    x = (x | x << 2) & 0x1249249249249249;
    x
}

#[inline(always)]
fn wrap_index(c: isize, d: usize) -> usize {
    c.rem_euclid(d as isize) as usize
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    #[test]
    fn spread_bits_interleaves() {
        assert_eq!(spread_bits(0b1011), 0b001_000_001_001);
        assert_eq!(spread_bits(1 << 20), 1 << 60);
    }

    /// Every pair closer than r_i + r_j + skin is visited exactly once, for a wide size range.
    fn check_against_brute_force(periodic: Option<Periodic>) {
        let mut rng = SplitMix64::new(12345);
        let n = 600;
        let mut pos = Vec::new();
        let mut rad = Vec::new();
        for _ in 0..n {
            let mut p = DVec3::new(
                rng.next_f64() * 0.1,
                rng.next_f64() * 0.05,
                rng.next_f64() * 0.08,
            );
            if let Some(pb) = periodic {
                p = pb.wrap(p);
            }
            pos.push(p);
            rad.push(if rng.next_f64() < 0.3 {
                0.0006
            } else {
                0.004 * (0.7 + 0.3 * rng.next_f64())
            });
        }
        let skin = 0.0016;
        let grid = MultiGrid::build(&pos, &rad, skin, periodic);
        let dist = |a: usize, b: usize| {
            let d = pos[a] - pos[b];
            match periodic {
                Some(pb) => pb.minimum_image(d).length(),
                None => d.length(),
            }
        };
        let mut found = std::collections::BTreeMap::new();
        for p in 0..n {
            grid.for_each_candidate(p, pos[p], rad[p], |q| {
                if dist(p, q) < rad[p] + rad[q] + skin {
                    *found.entry((p.min(q), p.max(q))).or_insert(0) += 1;
                }
            });
        }
        let mut expected = 0;
        for a in 0..n {
            for b in a + 1..n {
                if dist(a, b) < rad[a] + rad[b] + skin {
                    expected += 1;
                    assert_eq!(found.get(&(a, b)), Some(&1), "pair {a} {b}");
                }
            }
        }
        assert_eq!(found.len(), expected);
        assert!(expected > 100);
    }

    #[test]
    fn finds_every_pair_once() {
        check_against_brute_force(None);
    }

    #[test]
    fn finds_every_pair_once_across_a_periodic_boundary() {
        check_against_brute_force(Some(Periodic {
            axis: 1,
            lo_m: 0.0,
            hi_m: 0.05,
        }));
    }
}
