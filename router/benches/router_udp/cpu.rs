//! CPU time of a router, read from /proc: the sum over the threads that are the router (all of a
//! peer process's threads; the tokio workers of the in-process router) of the time they ran,
//! from `schedstat` (nanoseconds) or, where that is absent, `stat` utime + stime (clock ticks).

use std::fs;
use std::time::Duration;

/// Clock ticks per second of /proc/<pid>/stat on Linux (USER_HZ).
const TICKS_PER_SECOND: u64 = 100;

/// CPU time so far of the threads of process `pid` whose name `keep` accepts.
pub fn threads_cpu(pid: u32, keep: impl Fn(&str) -> bool) -> Duration {
    let Ok(tasks) = fs::read_dir(format!("/proc/{pid}/task")) else {
        return Duration::ZERO;
    };
    tasks
        .flatten()
        .filter(|task| fs::read_to_string(task.path().join("comm")).is_ok_and(|c| keep(c.trim())))
        .map(|task| {
            let path = task.path();
            fs::read_to_string(path.join("schedstat"))
                .ok()
                .and_then(|s| s.split_whitespace().next()?.parse::<u64>().ok())
                .filter(|&ns| ns > 0)
                .map(Duration::from_nanos)
                .or_else(|| stat_cpu(&fs::read_to_string(path.join("stat")).ok()?))
                .unwrap_or(Duration::ZERO)
        })
        .sum()
}

/// utime + stime of one /proc stat line (fields 14 and 15, after the parenthesised name).
fn stat_cpu(stat: &str) -> Option<Duration> {
    let after_name = &stat[stat.rfind(')')? + 1..];
    let mut fields = after_name.split_whitespace().skip(11);
    let utime: u64 = fields.next()?.parse().ok()?;
    let stime: u64 = fields.next()?.parse().ok()?;
    Some(Duration::from_millis((utime + stime) * 1000 / TICKS_PER_SECOND))
}
