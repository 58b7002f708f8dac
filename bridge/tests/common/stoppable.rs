//! A run of `hpgr run` that a test stops by a signal (Unix).

use std::io::Read;
use std::process::{Command, Stdio};

/// A run of `hpgr run` to be stopped by a signal: killed when dropped, so that a failed
/// assertion does not leave it going.
pub struct StoppableRun {
    child: std::process::Child,
    dir: std::path::PathBuf,
    stdout: Option<std::thread::JoinHandle<String>>,
    stderr: Option<std::thread::JoinHandle<String>>,
}

/// How a [`StoppableRun`] ended.
pub struct StoppedRun {
    /// How the process ended.
    pub status: std::process::ExitStatus,
    /// What it wrote to stdout.
    pub stdout: String,
    /// What it wrote to stderr.
    pub stderr: String,
    /// Its summary JSON.
    pub summary: serde_json::Value,
}

impl StoppableRun {
    /// Starts `hpgr run ARGS --out DIR/stopped.mcap --summary DIR/stopped.json` in a fresh
    /// `dir` with SIGINT and SIGTERM at their defaults (SIGINT ignored with `ignore_sigint`,
    /// as for a shell script's `&` job), and waits until its recording appears: the run has
    /// begun and its handler is in place.
    pub fn start(dir: std::path::PathBuf, args: &[&str], ignore_sigint: bool) -> Self {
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

    /// Sends `signal` to the run.
    pub fn signal(&self, signal: i32) {
        // SAFETY: a plain kill(2) of the child's pid.
        assert_eq!(unsafe { libc::kill(self.child.id() as i32, signal) }, 0);
    }

    /// Whether the run is still going.
    pub fn is_running(&mut self) -> bool {
        self.child.try_wait().unwrap().is_none()
    }

    /// Kills the run (SIGKILL: it writes nothing more) and waits for it.
    pub fn kill(mut self) -> std::process::ExitStatus {
        self.child.kill().unwrap();
        self.child.wait().unwrap()
    }

    /// Waits (at most 2 min) for the run to end; its summary must have been written.
    pub fn finish(mut self) -> StoppedRun {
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
