//! CPU time of the process, for run reports.

/// CPU time (user + system) consumed so far by the whole process, all threads, in seconds.
///
/// Read from `/proc/self/stat` (fields 14 and 15, in clock ticks of 1/100 s, the Linux value of
/// `USER_HZ` on every mainstream architecture), so the resolution is 10 ms. `None` off Linux or
/// when the file cannot be parsed. This is the crate's only contact with the file system, and
/// it only reads the kernel's view of this process.
pub fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The command name (field 2) is in parentheses and may contain spaces: split after it.
    let rest = &stat[stat.rfind(')')? + 1..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    // `rest` starts at field 3 (state), so field k is at index k - 3.
    let utime: f64 = fields.get(14 - 3)?.parse().ok()?;
    let stime: f64 = fields.get(15 - 3)?.parse().ok()?;
    const USER_HZ: f64 = 100.0;
    Some((utime + stime) / USER_HZ)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_time_advances_with_work() {
        let Some(t0) = cpu_seconds() else { return };
        // Spin until the 10 ms clock has advanced by 30 ms; the machine is shared, so bound the
        // wait in wall time rather than expecting CPU = wall.
        let start = std::time::Instant::now();
        let mut acc = 0.0f64;
        let mut t1 = t0;
        while t1 - t0 < 0.03 && start.elapsed().as_secs_f64() < 5.0 {
            for k in 0..10_000 {
                acc += (k as f64).sqrt();
            }
            t1 = cpu_seconds().unwrap();
        }
        assert!(acc > 0.0);
        assert!(t1 - t0 >= 0.03, "cpu clock advanced by {} s in 5 s of spinning", t1 - t0);
        assert!(t1 - t0 <= start.elapsed().as_secs_f64() * 2.0 + 0.02, "one thread cannot use more than 2 cores' time");
    }
}
