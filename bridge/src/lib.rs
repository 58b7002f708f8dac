//! hpgr-bridge: the co-simulation master of hpgr-cosim, its scenes, and the `hpgr` command line.

pub mod bench;
pub mod cosim;
pub mod hydraulics;
pub mod machine;
pub mod output_files;
pub mod pbm;
pub mod record;
pub mod report;
pub mod run;
pub mod scene;
pub mod springs;
