//! The samples an [`IoData`](super::IoData) holds were checked finite when it was made,
//! and it never changes them: each live record's two buffers are listed here (a
//! [`Mark`] per buffer, removed when the record is dropped or gives its samples back),
//! so that [`crate::error::check_finite`] passes a slice that lies inside one of them
//! without reading it again. The estimators each check their input (they take slices,
//! which need not come from a record); on a record's own samples, that check is now
//! made once, at construction, instead of once per estimator call.
//!
//! Soundness: while a record is alive its buffers are allocated, not moved (moving the
//! record moves the `Vec` headers, not the heap data), and not written (the fields are
//! private; [`super::IoData::detrended`] removes the marks before it writes). A slice
//! that lies inside a listed buffer therefore holds the checked samples. A [`Mark`] is
//! the record's first field, so it is dropped, and the range removed, before the
//! buffer is freed and its memory can hold anything else.

use std::sync::Mutex;

/// The address ranges (`start..end`, bytes) of the buffers known to be finite.
static FINITE: Mutex<Vec<(usize, usize)>> = Mutex::new(Vec::new());

fn list() -> std::sync::MutexGuard<'static, Vec<(usize, usize)>> {
    FINITE.lock().unwrap_or_else(|p| p.into_inner())
}

fn range(x: &[f64]) -> (usize, usize) {
    let start = x.as_ptr() as usize;
    (start, start + std::mem::size_of_val(x))
}

/// One buffer listed as finite while the mark lives.
pub(crate) struct Mark {
    range: (usize, usize),
}

impl Mark {
    /// List `x` (which the caller has checked, or which is a copy of checked samples) as
    /// finite until the mark is dropped. `x` must not be written while the mark lives.
    pub(crate) fn new(x: &[f64]) -> Mark {
        let range = range(x);
        if range.0 != range.1 {
            list().push(range);
        }
        Mark { range }
    }
}

impl Drop for Mark {
    fn drop(&mut self) {
        if self.range.0 == self.range.1 {
            return;
        }
        let mut l = list();
        if let Some(k) = l.iter().position(|r| *r == self.range) {
            l.swap_remove(k);
        }
    }
}

/// Whether `x` lies inside a buffer listed as finite (an empty `x`: no).
pub(crate) fn known(x: &[f64]) -> bool {
    let (s, e) = range(x);
    s != e && list().iter().any(|&(rs, re)| rs <= s && e <= re)
}

/// Whether a buffer starting at address `start` is listed (tests).
#[cfg(test)]
pub(crate) fn listed(start: usize) -> bool {
    list().iter().any(|r| r.0 == start)
}
