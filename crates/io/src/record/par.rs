//! Work on a record's channels, one channel per core (`std::thread::scope`), with the
//! results in the channels' order: what each channel's work computes is the same as on
//! one thread, bit for bit, and the first channel's error is still the first.

use std::sync::Mutex;

/// Channels with fewer samples than this in all are done on the calling thread (a
/// thread costs more than their work).
pub(crate) const PAR_MIN: usize = 1 << 16;

/// `items.map(f)`, in order; on up to `available_parallelism` threads when `big`.
pub(crate) fn map<T: Send, R: Send>(big: bool, items: Vec<T>, f: impl Fn(T) -> R + Sync) -> Vec<R> {
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(items.len());
    if !big || threads <= 1 {
        return items.into_iter().map(f).collect();
    }
    let n = items.len();
    let queue = Mutex::new(items.into_iter().enumerate());
    let out: Mutex<Vec<Option<R>>> = Mutex::new((0..n).map(|_| None).collect());
    std::thread::scope(|s| {
        let work = || {
            loop {
                let next = queue.lock().unwrap_or_else(|p| p.into_inner()).next();
                let Some((k, x)) = next else { break };
                let r = f(x);
                out.lock().unwrap_or_else(|p| p.into_inner())[k] = Some(r);
            }
        };
        for _ in 1..threads {
            s.spawn(work);
        }
        work();
    });
    out.into_inner()
        .unwrap_or_else(|p| p.into_inner())
        .into_iter()
        .flatten()
        .collect()
}

#[cfg(test)]
mod tests {
    #[test]
    fn results_come_in_the_items_order_on_threads_or_not() {
        let items: Vec<u64> = (0..37).collect();
        let f = |x: u64| (0..x * 1000).fold(x, |a, b| a.wrapping_mul(31).wrapping_add(b));
        let one = super::map(false, items.clone(), f);
        let many = super::map(true, items.clone(), f);
        assert_eq!(one, many);
        assert_eq!(one, items.into_iter().map(f).collect::<Vec<_>>());
    }
}
