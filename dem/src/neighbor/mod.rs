//! Contact detection: a multi-level cell grid, the Verlet pair list with its contact history, and
//! the per-particle wall candidate list.

pub mod grid;
pub mod pair_list;
pub mod periodic;
pub mod wall_list;

pub use grid::MultiGrid;
pub use pair_list::PairList;
pub use periodic::Periodic;
pub use wall_list::{WallHistory, WallList};
