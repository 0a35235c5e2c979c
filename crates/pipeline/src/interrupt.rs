//! Ctrl-C (SIGINT) and SIGTERM during a run ([`crate::ExecOptions::stop_on_signal`]).
//!
//! While an executor that asked for it runs, the first SIGINT or SIGTERM only records the
//! signal; the executor sees it within its polling interval, removes the staging directories
//! of the tasks it is running and ends the process with exit code 128 + the signal's number
//! (130 for SIGINT, 143 for SIGTERM), which also ends the running tasks' threads: a task is
//! engine code that cannot be stopped from outside its process. A second signal before then
//! takes the signal's default action at once (the process dies by it). Outside such a run the
//! signals keep their default action. The handlers are registered once per process, with
//! `signal-hook` (each action only stores to an atomic, which is async-signal-safe).

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::OnceLock;

use signal_hook::consts::{SIGINT, SIGTERM};

/// The signals a run stops on.
pub const SIGNALS: [i32; 2] = [SIGINT, SIGTERM];

/// The first signal received while a watching run was active (0: none).
static RECEIVED: AtomicUsize = AtomicUsize::new(0);
/// True: a signal takes its default action (no run watches, or one signal was already seen).
static DEFAULT_ACTION: AtomicBool = AtomicBool::new(true);
/// Runs (executors) of this process that watch.
static ACTIVE: AtomicUsize = AtomicUsize::new(0);
static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();

fn register() -> Result<(), String> {
    for sig in SIGNALS {
        // In this order: the default action when armed, else record the signal and arm the
        // default action for the next one.
        signal_hook::flag::register_conditional_default(sig, &DEFAULT_ACTION)
            .map_err(|e| e.to_string())?;
        signal_hook::flag::register_usize(sig, &RECEIVED, sig as usize)
            .map_err(|e| e.to_string())?;
        signal_hook::flag::register(sig, &DEFAULT_ACTION).map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// An active watch: signals are recorded instead of killing the process until it is dropped.
#[derive(Debug)]
pub struct Watch(());

impl Watch {
    /// Start watching (registering the handlers the first time).
    pub fn start() -> std::io::Result<Watch> {
        REGISTERED.get_or_init(register).clone().map_err(std::io::Error::other)?;
        if ACTIVE.fetch_add(1, Ordering::SeqCst) == 0 {
            RECEIVED.store(0, Ordering::SeqCst);
            DEFAULT_ACTION.store(false, Ordering::SeqCst);
        }
        Ok(Watch(()))
    }

    /// The signal received since watching began, if any.
    pub fn received(&self) -> Option<i32> {
        match RECEIVED.load(Ordering::SeqCst) {
            0 => None,
            s => Some(s as i32),
        }
    }
}

impl Drop for Watch {
    fn drop(&mut self) {
        if ACTIVE.fetch_sub(1, Ordering::SeqCst) == 1 {
            DEFAULT_ACTION.store(true, Ordering::SeqCst);
        }
    }
}

/// The exit code of a run stopped by `signal`: 128 + its number, as a shell reports a process
/// killed by it.
pub fn exit_code(signal: i32) -> i32 {
    128 + signal
}

/// The signal's name.
pub fn name(signal: i32) -> &'static str {
    match signal {
        SIGINT => "SIGINT (Ctrl-C)",
        SIGTERM => "SIGTERM",
        _ => "a signal",
    }
}
