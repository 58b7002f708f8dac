//! `hpgr-mbd`: serves an MBD model over stdin/stdout (see `hpgr_mbd::process`).

fn main() {}
