//! Stopping a run cleanly on SIGINT (Ctrl-C) or SIGTERM (`kill`, a batch system's time limit).
//!
//! A run of hours must not lose what it did when it is stopped: after
//! [`stop_runs_on_signals`], the first of these signals only sets a flag, which the stepping
//! loops read between steps ([`requested_stop`]). The run then ends as a failed run does: the
//! recording is finished (summary and footer written), the summary says why it stopped, and the
//! steady window found so far is summarised. A second signal ends the process at once (the
//! handler resets itself), for when even that takes too long.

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

    /// The exit status a shell gives a process this signal ended, 128 + the signal's number.
    pub fn exit_code(self) -> u8 {
        u8::try_from(128 + self.0).unwrap_or(1)
    }
}

/// Makes the first SIGINT or SIGTERM ask the running run to stop (see the module's doc) instead
/// of ending the process. Call it once, early in `main`.
pub fn stop_runs_on_signals() {
    #[cfg(unix)]
    for signal in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: the handler only stores to an atomic, which is async-signal-safe; the
        // sigaction struct is zeroed (an empty mask) before its fields are set.
        unsafe {
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = record_stop_signal as extern "C" fn(libc::c_int) as usize;
            // SA_RESETHAND: a second signal gets the default action and ends the process.
            // SA_RESTART: the run's file writes are not interrupted.
            action.sa_flags = libc::SA_RESETHAND | libc::SA_RESTART;
            libc::sigemptyset(&mut action.sa_mask);
            libc::sigaction(signal, &action, std::ptr::null_mut());
        }
    }
}

#[cfg(unix)]
extern "C" fn record_stop_signal(signal: libc::c_int) {
    STOP_SIGNAL.store(signal, Ordering::Relaxed);
}

/// The signal that asked the run to stop, if one did.
pub fn requested_stop() -> Option<StopSignal> {
    match STOP_SIGNAL.load(Ordering::Relaxed) {
        0 => None,
        signal => Some(StopSignal(signal)),
    }
}
