//! CPU time of the calling thread, for the time a task's threads spent computing (and of the
//! process or its children, for benchmarks of the executor itself).
//!
//! Unlike wall time it does not count the time a task waited for a core (a loaded host) or
//! was stopped (`SIGSTOP`, a suspended job): a task's recorded time should describe the task,
//! not the machine's other load. The clock is POSIX `CLOCK_THREAD_CPUTIME_ID` (Linux, macOS,
//! the BSDs); where it is missing the reading is `None` and callers fall back to wall time.

/// CPU seconds the calling thread has run since it started, `None` where the clock is missing.
pub fn thread_cpu_seconds() -> Option<f64> {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `clock_gettime` writes one `timespec` through the pointer, which is valid and
    // exclusive for the call; it has no other effect.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    (rc == 0).then_some(ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9)
}

/// Whose CPU time [`rusage_seconds`] reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Who {
    /// The calling process, all its threads.
    Process,
    /// The calling process's children that have been waited for (their descendants
    /// included where those were waited for in turn).
    Children,
}

/// User plus system CPU seconds of `who` (`getrusage`), `None` if the call fails.
pub fn rusage_seconds(who: Who) -> Option<f64> {
    // SAFETY: `rusage` is plain data, for which all-zero bytes are a valid value.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    let w = match who {
        Who::Process => libc::RUSAGE_SELF,
        Who::Children => libc::RUSAGE_CHILDREN,
    };
    // SAFETY: `getrusage` writes one `rusage` through the pointer, which is valid and
    // exclusive for the call; it has no other effect.
    let rc = unsafe { libc::getrusage(w, &mut ru) };
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    (rc == 0).then(|| tv(ru.ru_utime) + tv(ru.ru_stime))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};

    /// A thread that sleeps accrues (almost) no CPU time; one that spins accrues CPU time, never
    /// more than its wall time. Load-independent: the spin runs until the clock has advanced
    /// 50 ms (a loaded host only makes that take longer; 30 s of wall time is the give-up).
    #[test]
    fn sleeping_costs_no_cpu_and_spinning_does() {
        let t0 = thread_cpu_seconds().expect("CLOCK_THREAD_CPUTIME_ID on the test platforms");
        std::thread::sleep(Duration::from_millis(200));
        let slept = thread_cpu_seconds().unwrap() - t0;
        assert!((0.0..0.05).contains(&slept), "{slept} s of CPU while sleeping 0.2 s");
        let (w, c0) = (Instant::now(), thread_cpu_seconds().unwrap());
        let mut x = 0u64;
        while thread_cpu_seconds().unwrap() - c0 < 0.05 && w.elapsed() < Duration::from_secs(30) {
            x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
        }
        let spun = thread_cpu_seconds().unwrap() - c0;
        assert!(
            spun >= 0.05 && spun <= w.elapsed().as_secs_f64() + 0.01,
            "{spun} s of CPU in {:?} of spinning",
            w.elapsed()
        );
    }
}
