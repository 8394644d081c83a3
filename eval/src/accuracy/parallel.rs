//! A minimal work-sharing map over threads (std only): jobs are taken in order from a shared
//! counter, results come back in job order, so the output is deterministic.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Applies `f` to every job on `threads` threads; `on_done(done, total)` after each job.
pub fn par_map<J: Sync, R: Send>(
    jobs: &[J],
    threads: usize,
    f: impl Fn(&J) -> R + Sync,
    on_done: impl Fn(usize, usize) + Sync,
) -> Vec<R> {
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<R>>> = Mutex::new((0..jobs.len()).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..threads.clamp(1, jobs.len().max(1)) {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(job) = jobs.get(i) else { break };
                let r = f(job);
                if let Ok(mut slots) = results.lock() {
                    slots[i] = Some(r);
                }
                on_done(done.fetch_add(1, Ordering::Relaxed) + 1, jobs.len());
            });
        }
    });
    results.into_inner().unwrap_or_default().into_iter().flatten().collect()
}
