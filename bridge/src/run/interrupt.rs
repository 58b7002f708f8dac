//! Stopping a run cleanly on SIGINT (Ctrl-C) or SIGTERM (`kill`, a batch system's time limit).
//!
//! A run of hours must not lose what it did when it is stopped: after
//! [`stop_runs_on_signals`], the first of these signals only sets a flag, which the stepping
//! loops read between steps ([`requested_stop`]). The run then ends as a failed run does: the
//! recording is finished (summary and footer written), the summary says why it stopped, and the
//! steady window found so far is summarised. Once everything is written, [`end_by_stop_signal`]
//! ends the process by that signal, as if it had not been caught, so that a shell or a batch
//! system sees what happened. A second signal ends the process at once.

use std::sync::atomic::{AtomicI32, Ordering};

/// The signal that asked the run to stop, or 0.
static STOP_SIGNAL: AtomicI32 = AtomicI32::new(0);

/// A signal that asked a run to stop.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StopSignal(i32);

impl StopSignal {
    /// Its name, e.g. `SIGINT`.
    pub fn name(self) -> String {
        #[cfg(unix)]
        match self.0 {
            libc::SIGINT => return "SIGINT".into(),
            libc::SIGTERM => return "SIGTERM".into(),
            _ => {}
        }
        format!("signal {}", self.0)
    }
}

impl serde::Serialize for StopSignal {
    /// As its name (`"SIGINT"`).
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(&self.name())
    }
}

/// Makes the first SIGINT or SIGTERM ask the running run to stop (see the module's doc) instead
/// of ending the process. `hpgr run` calls it once the scene is loaded, just before the run.
/// A signal its parent set to be ignored (a shell's `&` job) stays ignored.
pub fn stop_runs_on_signals() {
    #[cfg(unix)]
    for signal in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: the handler only touches an atomic and calls signal(2) and raise(3), which
        // are async-signal-safe; `sigemptyset` empties the mask of the zeroed struct.
        unsafe {
            let mut old: libc::sigaction = std::mem::zeroed();
            if libc::sigaction(signal, std::ptr::null(), &mut old) != 0
                || old.sa_sigaction == libc::SIG_IGN
            {
                continue;
            }
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = record_stop_signal as extern "C" fn(libc::c_int) as usize;
            // A blocking read or write of the MBD process's pipes is resumed, not failed.
            action.sa_flags = libc::SA_RESTART;
            libc::sigemptyset(&mut action.sa_mask);
            libc::sigaction(signal, &action, std::ptr::null_mut());
        }
    }
}

/// The first stop signal is stored; any later one (of either kind) ends the process at once.
#[cfg(unix)]
extern "C" fn record_stop_signal(signal: libc::c_int) {
    if STOP_SIGNAL
        .compare_exchange(0, signal, Ordering::Relaxed, Ordering::Relaxed)
        .is_err()
    {
        // The signal is blocked while its handler runs, so it is delivered, with its default
        // action, when the handler returns.
        raise_with_default_action(signal);
    }
}

/// Restores `signal`'s default action and raises it in the calling thread (async-signal-safe:
/// signal(2) and raise(3) only).
#[cfg(unix)]
fn raise_with_default_action(signal: libc::c_int) {
    // SAFETY: both calls are async-signal-safe and take any signal number.
    unsafe {
        libc::signal(signal, libc::SIG_DFL);
        libc::raise(signal);
    }
}

/// The signal that asked the run to stop, if one did.
pub fn requested_stop() -> Option<StopSignal> {
    match STOP_SIGNAL.load(Ordering::Relaxed) {
        0 => None,
        signal => Some(StopSignal(signal)),
    }
}

/// If a stop signal arrived, ends the process by it (its default action), as if it had never
/// been caught: call it once everything the run writes is written. Returns if none arrived (or
/// where signals cannot be raised).
pub fn end_by_stop_signal() {
    #[cfg(unix)]
    if let Some(StopSignal(signal)) = requested_stop() {
        raise_with_default_action(signal);
    }
}
