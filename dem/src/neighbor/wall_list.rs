//! Per-particle wall candidates: the walls each particle may touch before the next rebuild,
//! each with the tangential history of its touches keyed by wall element.

use glam::DVec3;
use rayon::prelude::*;

use super::pair_list::{CHUNK, NEW_SLOT};
use crate::wall::MAX_TOUCHES_PER_WALL;

/// Contact history of one particle with one wall: one entry per wall element touched.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WallHistory {
    /// Number of entries in use.
    pub len: u8,
    /// Wall element of each entry.
    pub element: [u32; MAX_TOUCHES_PER_WALL],
    /// Tangential displacement of the particle relative to the wall, m.
    pub shear_m: [DVec3; MAX_TOUCHES_PER_WALL],
    /// EPSD rolling spring torque on the particle, N·m.
    pub rolling_nm: [DVec3; MAX_TOUCHES_PER_WALL],
}

impl Default for WallHistory {
    fn default() -> Self {
        Self {
            len: 0,
            element: [0; MAX_TOUCHES_PER_WALL],
            shear_m: [DVec3::ZERO; MAX_TOUCHES_PER_WALL],
            rolling_nm: [DVec3::ZERO; MAX_TOUCHES_PER_WALL],
        }
    }
}

impl WallHistory {
    /// The (shear, rolling) history of `element`, zero when it was not touched.
    #[inline]
    pub fn find(&self, element: u32) -> (DVec3, DVec3) {
        for k in 0..self.len as usize {
            if self.element[k] == element {
                return (self.shear_m[k], self.rolling_nm[k]);
            }
        }
        (DVec3::ZERO, DVec3::ZERO)
    }
}

/// CSR by particle slot of (wall, history) candidates.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct WallList {
    /// CSR offsets by particle slot (len = particles + 1).
    pub offsets: Vec<u32>,
    /// Wall index of each candidate.
    pub wall: Vec<u32>,
    /// Contact history of each candidate.
    pub history: Vec<WallHistory>,
}

impl WallList {
    /// Builds the candidates of `n` particles among `wall_count` walls (`is_candidate(i, w)`),
    /// carrying over the history of `old` (see `PairList::build` for `new_to_old`).
    pub fn build(
        n: usize,
        wall_count: usize,
        is_candidate: impl Fn(usize, usize) -> bool + Sync,
        old: &WallList,
        new_to_old: Option<&[u32]>,
    ) -> WallList {
        let chunks: Vec<(Vec<u32>, Vec<u32>, Vec<WallHistory>)> = (0..n.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let range = c * CHUNK..((c + 1) * CHUNK).min(n);
                let mut counts = Vec::with_capacity(range.len());
                let mut walls = Vec::new();
                let mut history = Vec::new();
                for i in range {
                    let before = walls.len();
                    for w in 0..wall_count {
                        if is_candidate(i, w) {
                            walls.push(w as u32);
                            history.push(old.history_of(i, w as u32, new_to_old));
                        }
                    }
                    counts.push((walls.len() - before) as u32);
                }
                (counts, walls, history)
            })
            .collect();
        let mut list = WallList {
            offsets: Vec::with_capacity(n + 1),
            ..WallList::default()
        };
        list.offsets.push(0);
        for (counts, walls, history) in chunks {
            let mut at = *list.offsets.last().unwrap();
            for c in counts {
                at += c;
                list.offsets.push(at);
            }
            list.wall.extend_from_slice(&walls);
            list.history.extend_from_slice(&history);
        }
        list
    }

    fn history_of(&self, i: usize, wall: u32, new_to_old: Option<&[u32]>) -> WallHistory {
        let io = match new_to_old {
            Some(map) => map[i],
            None => i as u32,
        };
        if io == NEW_SLOT || io as usize + 1 >= self.offsets.len() {
            return WallHistory::default();
        }
        let seg = self.offsets[io as usize] as usize..self.offsets[io as usize + 1] as usize;
        for k in seg {
            if self.wall[k] == wall {
                return self.history[k];
            }
        }
        WallHistory::default()
    }

    /// Number of candidates.
    pub fn len(&self) -> usize {
        self.wall.len()
    }

    /// True when no particle is near a wall.
    pub fn is_empty(&self) -> bool {
        self.wall.is_empty()
    }
}
