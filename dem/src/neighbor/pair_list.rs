//! The Verlet pair list: every particle pair closer than r_i + r_j + skin, with the contact
//! history (tangential displacement, rolling spring torque, the overlap offset of fragments of
//! one parent) kept across rebuilds.
//!
//! Storage is CSR by owner: the pairs owned by slot i are `offsets[i]..offsets[i + 1]`, each
//! naming its `partner`. The force loop works on chunks of owners; a pair whose partner lies in
//! another chunk (a *crossing* pair) writes the partner's side into a slot of the partner
//! buffer. Each chunk's slots form one segment, ordered by partner, and a reverse CSR lists per
//! particle the slots it collects, so the partner sides are gathered in a fixed order and read
//! as a few sequential streams.

use glam::DVec3;
use rayon::prelude::*;

use super::{MultiGrid, Periodic};

/// Slot map entry of a particle that did not exist at the previous build.
pub const NEW_SLOT: u32 = u32::MAX;

/// `cross_slot` of a pair whose partner is in the owner's chunk.
pub const IN_CHUNK: u32 = u32::MAX;

/// Particles per parallel work item of the neighbour build and the integrator.
pub const CHUNK: usize = 256;

/// Particles per work item of the force loop, from the particle count alone (never the thread
/// count, so results do not depend on it). Pairs inside one chunk are summed in place; only
/// pairs between chunks go through the per-pair partner store, so chunks are large.
pub fn force_chunk_len(particles: usize) -> usize {
    (particles / 16).clamp(512, 8192)
}

/// The contact history of one pair, owner relative to partner.
#[derive(Clone, Copy, Debug, Default)]
struct PairHistory {
    shear_m: DVec3,
    rolling_nm: DVec3,
    overlap_offset_m: f64,
}

/// The pair list with its contact history.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct PairList {
    /// Force-loop chunk length the reverse list was built for ([`force_chunk_len`]).
    pub chunk_len: usize,
    /// CSR offsets by owner slot (len = particles + 1).
    pub offsets: Vec<u32>,
    /// Partner slot of each pair.
    pub partner: Vec<u32>,
    /// Tangential displacement of each pair (owner relative to partner), m.
    pub shear_m: Vec<DVec3>,
    /// EPSD rolling spring torque on the owner, N·m (empty unless the EPSD model is on).
    pub rolling_nm: Vec<DVec3>,
    /// Overlap at which each pair's contact force starts, m (empty unless breakage is on):
    /// zero, except where a breakage event inserted a fragment overlapping (its siblings, and
    /// the parent's neighbours beyond the parent's own overlap); the pair pushes only beyond
    /// it. It follows the overlap down as the pair parts, and grows only with a shrunk
    /// fragment's growth (by as much as the overlap), so it stores no energy.
    pub overlap_offset_m: Vec<f64>,
    /// Partner-buffer slot of each crossing pair ([`IN_CHUNK`] for the others).
    pub cross_slot: Vec<u32>,
    /// Partner-buffer segment of each force chunk (len = chunks + 1).
    pub cross_offsets: Vec<u32>,
    /// Reverse CSR offsets by particle slot into `reverse_slot`.
    pub reverse_offsets: Vec<u32>,
    /// Partner-buffer slots each particle collects, increasing.
    pub reverse_slot: Vec<u32>,
}

impl PairList {
    /// Number of pairs.
    pub fn len(&self) -> usize {
        self.partner.len()
    }

    /// True when there is no pair.
    pub fn is_empty(&self) -> bool {
        self.partner.is_empty()
    }

    /// Builds the list for the current positions and carries over the history of `old`.
    ///
    /// `new_to_old[i]` is the slot that particle i had when `old` was built (or [`NEW_SLOT`]);
    /// `None` means the slots did not change.
    #[allow(clippy::too_many_arguments)]
    pub fn build(
        grid: &MultiGrid,
        positions_m: &[DVec3],
        radii_m: &[f64],
        skin_m: f64,
        periodic: Option<Periodic>,
        with_rolling_history: bool,
        with_overlap_offsets: bool,
        old: &PairList,
        new_to_old: Option<&[u32]>,
    ) -> PairList {
        let n = positions_m.len();
        struct Chunk {
            counts: Vec<u32>,
            partner: Vec<u32>,
            shear: Vec<DVec3>,
            rolling: Vec<DVec3>,
            offset: Vec<f64>,
        }
        let chunks: Vec<Chunk> = (0..n.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let range = c * CHUNK..((c + 1) * CHUNK).min(n);
                let mut out = Chunk {
                    counts: Vec::with_capacity(range.len()),
                    partner: Vec::with_capacity(range.len() * 8),
                    shear: Vec::new(),
                    rolling: Vec::new(),
                    offset: Vec::new(),
                };
                for p in range {
                    let before = out.partner.len();
                    let xp = positions_m[p];
                    let rp = radii_m[p];
                    grid.for_each_candidate(p, xp, rp, |q| {
                        let mut d = xp - positions_m[q];
                        if let Some(pb) = periodic {
                            d = pb.minimum_image(d);
                        }
                        let reach = rp + radii_m[q] + skin_m;
                        if d.length_squared() < reach * reach {
                            out.partner.push(q as u32);
                        }
                    });
                    out.partner[before..].sort_unstable();
                    out.counts.push((out.partner.len() - before) as u32);
                    for k in before..out.partner.len() {
                        let q = out.partner[k] as usize;
                        let h = old.history_of(p, q, new_to_old);
                        out.shear.push(h.shear_m);
                        if with_rolling_history {
                            out.rolling.push(h.rolling_nm);
                        }
                        if with_overlap_offsets {
                            out.offset.push(h.overlap_offset_m);
                        }
                    }
                }
                out
            })
            .collect();

        let total: usize = chunks.iter().map(|c| c.partner.len()).sum();
        let chunk_len = force_chunk_len(n);
        let mut list = PairList {
            chunk_len,
            offsets: Vec::with_capacity(n + 1),
            partner: Vec::with_capacity(total),
            shear_m: Vec::with_capacity(total),
            rolling_nm: Vec::with_capacity(if with_rolling_history { total } else { 0 }),
            overlap_offset_m: Vec::with_capacity(if with_overlap_offsets { total } else { 0 }),
            reverse_offsets: vec![0; n + 1],
            ..PairList::default()
        };
        list.offsets.push(0);
        for c in chunks {
            let mut at = *list.offsets.last().unwrap();
            for count in c.counts {
                at += count;
                list.offsets.push(at);
            }
            list.partner.extend_from_slice(&c.partner);
            list.shear_m.extend_from_slice(&c.shear);
            list.rolling_nm.extend_from_slice(&c.rolling);
            list.overlap_offset_m.extend_from_slice(&c.offset);
        }
        list.assign_cross_slots(n);
        list
    }

    /// Numbers the crossing pairs of each chunk, by partner then pair, and builds the reverse
    /// CSR over those slots.
    fn assign_cross_slots(&mut self, n: usize) {
        let chunk_len = self.chunk_len;
        let n_chunks = n.div_ceil(chunk_len);
        self.cross_slot = vec![IN_CHUNK; self.partner.len()];
        self.cross_offsets = vec![0; n_chunks + 1];
        let mut slot_partner = Vec::new();
        for c in 0..n_chunks {
            let first = self.offsets[c * chunk_len] as usize;
            let end = self.offsets[((c + 1) * chunk_len).min(n)] as usize;
            let mut crossing: Vec<u32> = (first..end)
                .filter(|&k| self.partner[k] as usize / chunk_len != c)
                .map(|k| k as u32)
                .collect();
            crossing.sort_unstable_by_key(|&k| (self.partner[k as usize], k));
            for k in crossing {
                self.cross_slot[k as usize] = slot_partner.len() as u32;
                slot_partner.push(self.partner[k as usize]);
            }
            self.cross_offsets[c + 1] = slot_partner.len() as u32;
        }
        for &q in &slot_partner {
            self.reverse_offsets[q as usize + 1] += 1;
        }
        for i in 0..n {
            self.reverse_offsets[i + 1] += self.reverse_offsets[i];
        }
        let mut fill = self.reverse_offsets.clone();
        self.reverse_slot = vec![0; slot_partner.len()];
        for (slot, &q) in slot_partner.iter().enumerate() {
            self.reverse_slot[fill[q as usize] as usize] = slot as u32;
            fill[q as usize] += 1;
        }
    }

    /// The overlap offset of the pair of slots `i` and `j`, m (zero when it is not listed or
    /// has none).
    pub fn overlap_offset(&self, i: usize, j: usize) -> f64 {
        if self.overlap_offset_m.is_empty() {
            return 0.0;
        }
        let find = |owner: usize, partner: usize| {
            let seg = self.offsets[owner] as usize..self.offsets[owner + 1] as usize;
            seg.into_iter()
                .find(|&k| self.partner[k] as usize == partner)
                .map(|k| self.overlap_offset_m[k])
        };
        find(i, j).or_else(|| find(j, i)).unwrap_or(0.0)
    }

    /// Number of partner-buffer slots (crossing pairs).
    pub fn cross_count(&self) -> usize {
        self.reverse_slot.len()
    }

    /// History of the pair (p, q) (current slots) in this (older) list, zero when the pair was
    /// not listed. A pair stored the other way round has its vectors negated.
    fn history_of(&self, p: usize, q: usize, new_to_old: Option<&[u32]>) -> PairHistory {
        let (po, qo) = match new_to_old {
            Some(map) => (map[p], map[q]),
            None => (p as u32, q as u32),
        };
        if po == NEW_SLOT || qo == NEW_SLOT || self.offsets.len() <= po.max(qo) as usize + 1 {
            return PairHistory::default();
        }
        let of = |k: usize, sign: f64| PairHistory {
            shear_m: sign * self.shear_m[k],
            rolling_nm: sign * self.rolling_nm.get(k).copied().unwrap_or(DVec3::ZERO),
            overlap_offset_m: self.overlap_offset_m.get(k).copied().unwrap_or(0.0),
        };
        let seg = |o: u32| self.offsets[o as usize] as usize..self.offsets[o as usize + 1] as usize;
        for k in seg(po) {
            if self.partner[k] == qo {
                return of(k, 1.0);
            }
        }
        for k in seg(qo) {
            if self.partner[k] == po {
                return of(k, -1.0);
            }
        }
        PairHistory::default()
    }
}
