//! The procedure's independent jobs on the machine's cores: at most as many threads as
//! it offers, each taking the next job in the list (so the longest go first), so that
//! no more fits hold their work buffers at once than there are cores, and no core
//! waits at a barrier while another still has a queue.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;

/// One job: a closure run once on one of the pool's threads.
pub(super) type Job<'a, T> = Box<dyn FnOnce() -> T + Send + 'a>;

/// Run `jobs` on at most `available_parallelism` threads, in list order; `done(i)` is
/// called on the calling thread as job `i` ends (in the order they end). Results are
/// in job order; a job that panicked gives `None`.
pub(super) fn run<'a, T: Send>(
    jobs: Vec<Job<'a, T>>,
    done: &mut dyn FnMut(usize),
) -> Vec<Option<T>> {
    let cores = std::thread::available_parallelism().map_or(1, |t| t.get());
    run_on(jobs, cores, done)
}

/// [`run`] on at most `threads` threads (at least one).
pub(super) fn run_on<'a, T: Send>(
    jobs: Vec<Job<'a, T>>,
    threads: usize,
    done: &mut dyn FnMut(usize),
) -> Vec<Option<T>> {
    let n = jobs.len();
    let threads = threads.max(1).min(n);
    let slots: Vec<Mutex<Option<Job<'a, T>>>> =
        jobs.into_iter().map(|j| Mutex::new(Some(j))).collect();
    let next = AtomicUsize::new(0);
    let mut out: Vec<Option<T>> = (0..n).map(|_| None).collect();
    let (tx, rx) = mpsc::channel::<(usize, Option<T>)>();
    std::thread::scope(|scope| {
        for _ in 0..threads {
            let tx = tx.clone();
            let (slots, next) = (&slots, &next);
            scope.spawn(move || {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= n {
                        break;
                    }
                    let job = slots[i].lock().ok().and_then(|mut s| s.take());
                    let r = job.and_then(|j| catch_unwind(AssertUnwindSafe(j)).ok());
                    if tx.send((i, r)).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        for (i, r) in rx {
            out[i] = r;
            done(i);
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_job_runs_once_and_results_keep_the_job_order() {
        let ran = AtomicUsize::new(0);
        let jobs: Vec<Job<'_, usize>> = (0..7usize)
            .map(|k| {
                let ran = &ran;
                Box::new(move || {
                    ran.fetch_add(1, Ordering::Relaxed);
                    if k == 3 {
                        panic!("job 3 fails");
                    }
                    k * k
                }) as Job<'_, usize>
            })
            .collect();
        let mut ended = Vec::new();
        let out = run(jobs, &mut |i| ended.push(i));
        assert_eq!(ran.load(Ordering::Relaxed), 7);
        ended.sort_unstable();
        assert_eq!(ended, (0..7).collect::<Vec<_>>());
        let want: Vec<Option<usize>> = (0..7).map(|k| (k != 3).then_some(k * k)).collect();
        assert_eq!(out, want);
        assert!(run::<u8>(Vec::new(), &mut |_| {}).is_empty());
        // On a given number of threads: never more of them at once.
        let (now, most) = (AtomicUsize::new(0), AtomicUsize::new(0));
        let jobs: Vec<Job<'_, usize>> = (0..9usize)
            .map(|k| {
                let (now, most) = (&now, &most);
                Box::new(move || {
                    let at = now.fetch_add(1, Ordering::SeqCst) + 1;
                    most.fetch_max(at, Ordering::SeqCst);
                    std::thread::sleep(std::time::Duration::from_millis(2));
                    now.fetch_sub(1, Ordering::SeqCst);
                    k
                }) as Job<'_, usize>
            })
            .collect();
        let out = run_on(jobs, 3, &mut |_| {});
        assert_eq!(out, (0..9).map(Some).collect::<Vec<_>>());
        assert!(most.load(Ordering::SeqCst) <= 3);
    }
}
