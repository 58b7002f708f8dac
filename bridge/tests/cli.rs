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

/// The summary JSON of a machine run on a roll `length_m` long at `speed` m/s: profile bins of
/// 6 mm over the roll sharing `rolls_kg_per_s` and its press force, and two more beyond each
/// end sharing `bypass_kg_per_s` when there is a bypass.
fn summary_json(length_m: f64, speed: f64, rolls_kg_per_s: f64, bypass_kg_per_s: f64) -> String {
    use hpgr_bridge::machine::MachineSummary;
    let inside = (length_m / 0.006).round() as usize;
    let beyond = if bypass_kg_per_s > 0.0 { 2 } else { 0 };
    let n = inside + 2 * beyond;
    let centres: Vec<f64> = (0..n)
        .map(|k| (k as f64 + 0.5 - 0.5 * n as f64) * 0.006)
        .collect();
    let inside_bin = |y: &f64| y.abs() < 0.5 * length_m;
    let machine = MachineSummary {
        roll_diameter_m: 1.0,
        roll_length_m: length_m,
        speed_m_per_s: speed,
        throughput_rolls_kg_per_s: rolls_kg_per_s,
        throughput_bypass_kg_per_s: bypass_kg_per_s,
        throughput_total_kg_per_s: rolls_kg_per_s + bypass_kg_per_s,
        power_fixed_w: 3000.0 * length_m / 0.024,
        power_floating_w: 2500.0 * length_m / 0.024,
        power_w: 5500.0 * length_m / 0.024,
        gap_m: 0.006,
        cylinder_force_n: 3.5e6 * length_m,
        force_profile_n: centres
            .iter()
            .map(|y| if inside_bin(y) { 2e4 } else { 0.0 })
            .collect(),
        force_profile_upper_n: vec![0.0; n],
        flow_profile_kg_per_s: centres
            .iter()
            .map(|y| {
                if inside_bin(y) {
                    rolls_kg_per_s / inside as f64
                } else {
                    bypass_kg_per_s / (2 * beyond) as f64
                }
            })
            .collect(),
        profile_bin_centres_m: centres,
        ..MachineSummary::default()
    };
    serde_json::json!({ "scene": "test", "machine": machine }).to_string()
}

/// `hpgr compose` writes a summary that `hpgr pbm` takes, and refuses runs of two machines
/// naming the files.
#[test]
fn a_composed_roll_goes_on_to_the_pbm() {
    let dir = std::env::temp_dir().join(format!("hpgr-compose-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (slice, ends, other, out) = (
        dir.join("slice.json"),
        dir.join("ends.json"),
        dir.join("other.json"),
        dir.join("roll.json"),
    );
    std::fs::write(&slice, summary_json(0.024, 0.5, 0.31, 0.0)).unwrap();
    std::fs::write(&ends, summary_json(0.048, 0.5, 0.19, 1.5)).unwrap();
    std::fs::write(&other, summary_json(0.048, 0.35, 0.19, 1.5)).unwrap();
    let hpgr = |args: &[&std::ffi::OsStr]| {
        Command::new(env!("CARGO_BIN_EXE_hpgr"))
            .args(args)
            .output()
            .unwrap()
    };
    let composed = hpgr(&[
        "compose".as_ref(),
        slice.as_os_str(),
        ends.as_os_str(),
        "--length-mm".as_ref(),
        "320".as_ref(),
        "--estimate".as_ref(),
        "centre-and-ends".as_ref(),
        "--summary".as_ref(),
        out.as_os_str(),
    ]);
    let table = String::from_utf8_lossy(&composed.stdout);
    assert!(composed.status.success(), "{composed:?}");
    // 0.31 kg/s × 272/24 + 0.19 between the rolls, 1.5 beside them: 3.6 × 5.2033 t/h in all.
    assert!(
        table.contains("| throughput bypass (t/h) | 5.40 |"),
        "{table}"
    );
    assert!(
        table.contains("| throughput total (t/h) | 18.73 |"),
        "{table}"
    );
    let feed = concat!(env!("CARGO_MANIFEST_DIR"), "/../data/pellet-feed.csv");
    let pbm = hpgr(&[
        "pbm".as_ref(),
        out.as_os_str(),
        "--feed".as_ref(),
        feed.as_ref(),
    ]);
    let text = String::from_utf8_lossy(&pbm.stdout);
    assert!(pbm.status.success(), "{pbm:?}");
    assert!(text.contains("| product |"), "{text}");
    let refused = hpgr(&[
        "compose".as_ref(),
        slice.as_os_str(),
        other.as_os_str(),
        "--length-mm".as_ref(),
        "320".as_ref(),
        "--estimate".as_ref(),
        "slice-and-bypass".as_ref(),
    ]);
    let error = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(1), "{error}");
    assert!(
        error.contains("other.json") && error.contains("roll speed"),
        "{error}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `hpgr run --set`: the run is the file's with the key changed, and its recording says so; a
/// bad key fails `hpgr check` naming the key and the file.
#[test]
fn a_run_records_its_overrides() {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/two-spheres.toml");
    let dir = std::env::temp_dir().join(format!("hpgr-cli-set-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("set.mcap");
    let summary = dir.join("set.json");
    let status = Command::new(env!("CARGO_BIN_EXE_hpgr"))
        .args([
            "run",
            scene,
            "--threads",
            "1",
            "--set",
            "simulation.duration_s=0.004",
        ])
        .args(["--set", "simulation.gravity_m_per_s2=[0, 0, 0]"])
        .arg("--out")
        .arg(&out)
        .arg("--summary")
        .arg(&summary)
        .output()
        .unwrap();
    assert!(status.status.success(), "{status:?}");
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    let (t, dt) = (
        run["simulated_time_s"].as_f64().unwrap(),
        run["dt_s"].as_f64().unwrap(),
    );
    // The run ends at the nearest whole step (the file's own 0.02 s is 5 times as long).
    assert!(
        (t - 0.004).abs() <= 0.5 * dt,
        "ran to {t} s (step {dt} s), not the 0.004 s set"
    );
    let info = hpgr_bridge::record::info(&out).unwrap();
    let entries = &info.metadata_record("run").unwrap().entries;
    assert_eq!(
        entries["scene_overrides"],
        "simulation.duration_s=0.004\nsimulation.gravity_m_per_s2=[0, 0, 0]"
    );
    let file = std::fs::read(scene).unwrap();
    assert_eq!(info.attachments.len(), 1);
    assert_eq!(
        info.attachments[0].size_bytes as usize,
        file.len(),
        "the file as given"
    );
    assert!(
        entries["scene"].contains("duration_s = 0.004"),
        "{}",
        entries["scene"]
    );
    assert!(!entries["scene"].contains("duration_s = 0.02"));

    let check = Command::new(env!("CARGO_BIN_EXE_hpgr"))
        .args(["check", scene, "--set", "simulation.duration=0.004"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&check.stderr);
    assert!(!check.status.success(), "{stderr}");
    assert!(
        stderr.contains("two-spheres.toml: simulation") && stderr.contains("`duration`"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A run of `hpgr run` to be stopped by a signal: killed when dropped, so that a failed
/// assertion does not leave it going.
struct StoppableRun {
    child: std::process::Child,
    dir: std::path::PathBuf,
    stdout: Option<std::thread::JoinHandle<String>>,
    stderr: Option<std::thread::JoinHandle<String>>,
}

/// How a [`StoppableRun`] ended.
struct StoppedRun {
    status: std::process::ExitStatus,
    stdout: String,
    stderr: String,
    summary: serde_json::Value,
}

impl StoppableRun {
    /// Starts `hpgr run ARGS --out DIR/stopped.mcap --summary DIR/stopped.json` in a fresh
    /// `dir` with SIGINT and SIGTERM at their defaults (SIGINT ignored with `ignore_sigint`,
    /// as for a shell script's `&` job), and waits until its recording appears: the run has
    /// begun and its handler is in place.
    fn start(dir: std::path::PathBuf, args: &[&str], ignore_sigint: bool) -> Self {
        use std::os::unix::process::CommandExt;
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let mut command = Command::new(env!("CARGO_BIN_EXE_hpgr"));
        command
            .args(args)
            .arg("--out")
            .arg(dir.join("stopped.mcap"))
            .arg("--summary")
            .arg(dir.join("stopped.json"))
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        // SAFETY: only signal(2), async-signal-safe, between fork and exec. The test process
        // may itself have been started with SIGINT ignored.
        unsafe {
            command.pre_exec(move || {
                let sigint = if ignore_sigint {
                    libc::SIG_IGN
                } else {
                    libc::SIG_DFL
                };
                libc::signal(libc::SIGINT, sigint);
                libc::signal(libc::SIGTERM, libc::SIG_DFL);
                Ok(())
            });
        }
        let mut child = command.spawn().unwrap();
        let read_all = |mut pipe: Box<dyn Read + Send>| {
            std::thread::spawn(move || {
                let mut text = String::new();
                let _ = pipe.read_to_string(&mut text);
                text
            })
        };
        let stdout = Some(read_all(Box::new(child.stdout.take().unwrap())));
        let stderr = Some(read_all(Box::new(child.stderr.take().unwrap())));
        let mut run = Self {
            child,
            dir,
            stdout,
            stderr,
        };
        let begun = std::time::Instant::now();
        while !run.dir.join("stopped.mcap").exists() {
            if let Some(status) = run.child.try_wait().unwrap() {
                let stderr = run.stderr.take().unwrap().join().unwrap();
                panic!("the run ended before it began recording: {status:?}: {stderr}");
            }
            assert!(
                begun.elapsed().as_secs() < 120,
                "the run did not begin in 2 min"
            );
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
        std::thread::sleep(std::time::Duration::from_secs(2));
        run
    }

    fn signal(&self, signal: i32) {
        // SAFETY: a plain kill(2) of the child's pid.
        assert_eq!(unsafe { libc::kill(self.child.id() as i32, signal) }, 0);
    }

    fn is_running(&mut self) -> bool {
        self.child.try_wait().unwrap().is_none()
    }

    /// Waits (at most 2 min) for the run to end; its summary must have been written.
    fn finish(mut self) -> StoppedRun {
        let begun = std::time::Instant::now();
        let status = loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                break status;
            }
            assert!(
                begun.elapsed().as_secs() < 120,
                "the run did not stop within 2 min"
            );
            std::thread::sleep(std::time::Duration::from_millis(50));
        };
        let stdout = self.stdout.take().unwrap().join().unwrap();
        let stderr = self.stderr.take().unwrap().join().unwrap();
        let text = std::fs::read_to_string(self.dir.join("stopped.json"))
            .unwrap_or_else(|e| panic!("no summary ({e}): {status:?}: {stderr}"));
        StoppedRun {
            status,
            stdout,
            stderr,
            summary: serde_json::from_str(&text).unwrap(),
        }
    }
}

impl Drop for StoppableRun {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Ctrl-C in a coupled machine run: the run stops at the next coupling step, as a failed run
/// does, with its recording finished, its summary and table written, and then ends by SIGINT.
#[test]
fn a_run_stopped_by_sigint_keeps_what_it_did() {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/pilot-base.toml");
    let dir = std::env::temp_dir().join(format!("hpgr-cli-sigint-{}", std::process::id()));
    let checkpoint = dir.join("stopped.ckpt");
    let checkpoint_arg = checkpoint.to_str().unwrap();
    let args = [
        "run",
        scene,
        "--quick",
        "--threads",
        "1",
        "--checkpoint",
        checkpoint_arg,
    ];
    let run = StoppableRun::start(dir.clone(), &args, false);
    run.signal(libc::SIGINT);
    let StoppedRun {
        status,
        stdout,
        stderr,
        summary,
    } = run.finish();
    assert_eq!(status.signal(), Some(libc::SIGINT), "{status:?}: {stderr}");
    assert!(stderr.contains("stopped by SIGINT at t = "), "{stderr}");
    assert!(
        stdout.contains("| throughput between the rolls (t/h) |"),
        "{stdout}"
    );
    let t = summary["simulated_time_s"].as_f64().unwrap();
    assert!(
        t > 0.0 && t < 0.8,
        "stopped at {t} s, the slice runs to 0.8 s"
    );
    assert!(
        summary["error"]
            .as_str()
            .unwrap()
            .starts_with("stopped by SIGINT"),
        "{}",
        summary["error"]
    );
    assert_eq!(summary["stopped_by"], "SIGINT");
    assert!(
        summary["machine"].is_object(),
        "the machine's summary is kept"
    );
    let info = hpgr_bridge::record::info(&dir.join("stopped.mcap")).unwrap();
    assert!(info.finished, "the recording is finished");
    let end_s = info.end_time_ns.unwrap() as f64 * 1e-9;
    assert!(
        (end_s - t).abs() < 1e-6,
        "recorded to {end_s} s, stopped at {t} s"
    );
    // The checkpoint is the stopped run's, to resume it (bridge/tests/checkpoint.rs).
    let saved = hpgr_bridge::run::checkpoint::Checkpoint::read(&checkpoint).unwrap();
    // The summary's JSON number is parsed back to within an ulp.
    assert!(
        (saved.time_s - t).abs() <= 1e-12 * t,
        "checkpoint at {} s, stopped at {t} s",
        saved.time_s
    );
    assert!(
        summary["checkpoint"]
            .as_str()
            .unwrap()
            .contains("stopped.ckpt"),
        "{}",
        summary["checkpoint"]
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A pure-DEM run (the other stepping loop) started with SIGINT ignored keeps ignoring it, and
/// SIGTERM stops it the same way, ending it by SIGTERM.
#[test]
fn a_pure_dem_run_ignores_an_ignored_sigint_and_stops_on_sigterm() {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/two-spheres.toml");
    let dir = std::env::temp_dir().join(format!("hpgr-cli-sigterm-{}", std::process::id()));
    let args = [
        "run",
        scene,
        "--threads",
        "1",
        "--set",
        "simulation.duration_s=1e4",
    ];
    let mut run = StoppableRun::start(dir.clone(), &args, true);
    run.signal(libc::SIGINT);
    std::thread::sleep(std::time::Duration::from_secs(1));
    assert!(run.is_running(), "an ignored SIGINT stopped the run");
    run.signal(libc::SIGTERM);
    let StoppedRun {
        status,
        stderr,
        summary,
        ..
    } = run.finish();
    assert_eq!(status.signal(), Some(libc::SIGTERM), "{status:?}: {stderr}");
    assert!(stderr.contains("stopped by SIGTERM at t = "), "{stderr}");
    assert_eq!(summary["stopped_by"], "SIGTERM");
    let t = summary["simulated_time_s"].as_f64().unwrap();
    assert!(t > 0.0 && t < 1e4, "stopped at {t} s");
    let info = hpgr_bridge::record::info(&dir.join("stopped.mcap")).unwrap();
    assert!(info.finished, "the recording is finished");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The checkpoint of a run stopped by Ctrl-C carries it on bit for bit: the stopped run
/// resumed to a later time ends as the run never stopped does, in its particles and its
/// machine, breakage and body figures (a coupled machine run with breakage: the pilot's quick
/// slice narrowed to 12 mm, its roll released at 0.02 s; bridge/tests/checkpoint.rs has more).
#[test]
fn a_run_stopped_by_sigint_resumes_from_its_checkpoint_bit_for_bit() {
    let scene = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenes/pilot-base-breakage.toml"
    );
    let dir = std::env::temp_dir().join(format!("hpgr-cli-resume-{}", std::process::id()));
    let path = |f: &str| dir.join(f).to_str().unwrap().to_string();
    let scene_args = [
        scene,
        "--quick",
        "--threads",
        "1",
        "--set",
        "machine.quick.slice_width_mm=12",
        "--set",
        "machine.press.release_s=0.02",
    ];
    let stopped_checkpoint = path("stopped.ckpt");
    let mut args = vec!["run"];
    args.extend(scene_args);
    args.extend(["--until", "0.3", "--checkpoint", &stopped_checkpoint]);
    let run = StoppableRun::start(dir.clone(), &args, false);
    run.signal(libc::SIGINT);
    let stopped = run.finish();
    assert_eq!(
        stopped.status.signal(),
        Some(libc::SIGINT),
        "{}",
        stopped.stderr
    );
    let t_stop = stopped.summary["simulated_time_s"].as_f64().unwrap();
    assert!(t_stop > 0.0 && t_stop < 0.3, "stopped at {t_stop} s");
    let end = format!("{:?}", t_stop + 0.02);
    let run_to_end = |extra: &[&str], name: &str| {
        let (particles, summary) = (path(&format!("{name}.csv")), path(&format!("{name}.json")));
        let output = Command::new(env!("CARGO_BIN_EXE_hpgr"))
            .arg("run")
            .args(scene_args)
            .args(["--until", &end, "--final-particles", &particles])
            .args(["--summary", &summary])
            .args(extra)
            .output()
            .unwrap();
        assert!(output.status.success(), "{name}: {output:?}");
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
        (std::fs::read_to_string(&particles).unwrap(), summary)
    };
    let (straight_particles, straight) = run_to_end(&[], "straight");
    let end_checkpoint = path("end.ckpt");
    let resume = [
        "--resume",
        &stopped_checkpoint,
        "--checkpoint",
        &end_checkpoint,
    ];
    let (resumed_particles, resumed) = run_to_end(&resume, "resumed");
    assert!(
        straight_particles == resumed_particles,
        "the particles differ"
    );
    for key in ["steps", "particles_end", "bodies", "machine", "breakage"] {
        assert_eq!(straight[key], resumed[key], "{key}");
    }
    assert_eq!(
        straight["coupling"]["final_x_m"],
        resumed["coupling"]["final_x_m"]
    );
    assert_eq!(resumed["resumed_at_s"], t_stop);
    std::fs::remove_dir_all(&dir).unwrap();
}
