//! The `hpgr` command line as a Unix tool.

#![cfg(unix)]

use std::io::Read;
use std::os::unix::process::ExitStatusExt;
use std::process::{Command, Stdio};

/// `hpgr check … | head -0`: the reader is gone before `hpgr` prints. It must end quietly
/// (SIGPIPE, or success if it printed first), not panic with "failed printing to stdout".
#[test]
fn a_closed_stdout_ends_quietly() {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/pilot-base.toml");
    let mut child = Command::new(env!("CARGO_BIN_EXE_hpgr"))
        .arg("check")
        .arg(scene)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let mut stderr = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut stderr)
        .unwrap();
    let status = child.wait().unwrap();
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(
        status.success() || status.signal() == Some(libc::SIGPIPE),
        "{status:?}: {stderr}"
    );
}
