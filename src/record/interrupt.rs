//! Stopping a recording run cleanly on Ctrl-C (SIGINT) or SIGTERM.
//!
//! [`Interrupt::install`] replaces the default action of both signals (end
//! the process at once, which leaves an `.rrd` without its footer and an MCAP
//! file without its summary) by a flag that the frame loop reads after each
//! frame ([`Interrupt::requested`]); the loop then stops, finishes its
//! recorder and exits with [`Interrupt::exit_code`] (128 + the signal's
//! number, as a shell reports a process killed by it). A second signal while
//! the first is being handled ends the process at once, so a stuck shutdown
//! can still be cut short; the files are then left as after a kill
//! ([`super::files`]: partial, recoverable with `handsim recover`).
//!
//! ```no_run
//! let interrupt = handsim::record::Interrupt::install()?;
//! for frame in 0..1000 {
//!     // ... step and record ...
//!     if let Some(signal) = interrupt.requested() {
//!         eprintln!("{signal}: stopping after frame {frame}");
//!         break;
//!     }
//! }
//! # Ok::<(), std::io::Error>(())
//! ```

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// A signal that asks the run to stop.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopSignal {
    /// SIGINT (Ctrl-C).
    Interrupt,
    /// SIGTERM.
    Terminate,
}

impl StopSignal {
    /// The signal's number.
    pub fn number(self) -> i32 {
        match self {
            Self::Interrupt => signal_hook::consts::SIGINT,
            Self::Terminate => signal_hook::consts::SIGTERM,
        }
    }
}

impl StopSignal {
    /// What a run stopped by this signal after `done` of `total` frames
    /// says: it finishes the recordings with the frames so far.
    pub fn stopped_after(self, done: usize, total: usize) -> String {
        format!(
            "{self} after {done} of {total} frames: finishing the recordings with those frames (a second signal quits at once)"
        )
    }
}

impl std::fmt::Display for StopSignal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Interrupt => "interrupted (SIGINT)",
            Self::Terminate => "terminated (SIGTERM)",
        })
    }
}

/// The flag set by SIGINT and SIGTERM once [`Interrupt::install`] is called.
#[derive(Clone, Debug)]
pub struct Interrupt {
    /// The signal's number, 0 while none came.
    signal: Arc<AtomicUsize>,
}

impl Interrupt {
    /// Handles SIGINT and SIGTERM from now on in this process: the first sets
    /// the flag, a second ends the process with status 130 or 143.
    pub fn install() -> std::io::Result<Self> {
        let signal = Arc::new(AtomicUsize::new(0));
        let armed = Arc::new(AtomicBool::new(false));
        for s in [StopSignal::Interrupt, StopSignal::Terminate] {
            let n = s.number();
            // the shutdown goes first: it ends the process only once armed
            signal_hook::flag::register_conditional_shutdown(n, 128 + n, Arc::clone(&armed))?;
            signal_hook::flag::register_usize(n, Arc::clone(&signal), n as usize)?;
            signal_hook::flag::register(n, Arc::clone(&armed))?;
        }
        Ok(Self { signal })
    }

    /// The signal that asked the run to stop, if one came.
    pub fn requested(&self) -> Option<StopSignal> {
        match self.signal.load(Ordering::SeqCst) {
            0 => None,
            n if n as i32 == signal_hook::consts::SIGTERM => Some(StopSignal::Terminate),
            _ => Some(StopSignal::Interrupt),
        }
    }

    /// The exit status for a run stopped by `signal`: 128 + its number.
    pub fn exit_code(signal: StopSignal) -> u8 {
        (128 + signal.number()) as u8
    }
}
