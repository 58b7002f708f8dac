//! Shared by the bridge's integration tests: running the Python MCAP checker, a run stopped by
//! a signal, the narrow pilot slice.

#![allow(dead_code)] // Each test file uses what it needs.

#[cfg(unix)]
pub mod stoppable;

use std::path::Path;
use std::process::Command;

/// Runs tests/python/check_mcap.py; `None` when python3 or its packages are missing.
pub fn run_python_checker(args: &[&str]) -> Option<std::process::Output> {
    let workspace = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let script = workspace.join("tests/python/check_mcap.py");
    assert!(script.is_file(), "{} is missing", script.display());
    let output = match Command::new("python3").arg(&script).args(args).output() {
        Ok(output) => output,
        Err(e) => {
            missing_python(&format!("python3 could not be started: {e}"));
            return None;
        }
    };
    if output.status.code() == Some(3) {
        missing_python(&String::from_utf8_lossy(&output.stderr));
        return None;
    }
    Some(output)
}

/// Fails when HPGR_REQUIRE_PYTHON_MCAP=1 (CI), else says loudly that the check was skipped.
pub fn missing_python(why: &str) {
    if std::env::var("HPGR_REQUIRE_PYTHON_MCAP").as_deref() == Ok("1") {
        panic!("HPGR_REQUIRE_PYTHON_MCAP=1 but the Python MCAP check cannot run: {why}");
    }
    // Written to the process's stderr directly, past the test harness's capture, so that it
    // shows in a plain `cargo test`.
    use std::io::Write as _;
    let _ = writeln!(
        std::io::stderr(),
        "\n************************************************************************\n\
         NOTE: the Python MCAP check was SKIPPED: {}\n\
         Install: python3 -m pip install mcap mcap-protobuf-support foxglove-schemas-protobuf\n\
         (CI sets HPGR_REQUIRE_PYTHON_MCAP=1 and fails instead.)\n\
         ************************************************************************\n",
        why.trim()
    );
}

/// `hpgr run` arguments after the scene for a quick coupled machine run with breakage: the
/// pilot's quick slice (`scenes/pilot-base.toml --quick`) narrowed to 12 mm, its
/// floating roll released at 0.02 s onto its stop, on one thread (0.1 s in about 2.5 s).
pub const NARROW_PILOT_ARGS: [&str; 7] = [
    "--quick",
    "--threads",
    "1",
    "--set",
    "machine.quick.slice_width_mm=12",
    "--set",
    "machine.press.release_s=0.02",
];

/// The pilot base case (its breakage under the source's rule).
pub const PILOT_BASE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/pilot-base.toml");
