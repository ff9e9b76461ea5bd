//! A small process-wide team of parked helper threads, for the stages that split one
//! call's work among the machine's cores without paying a thread spawn per call.
//!
//! [`team`] hands out the helpers (at most one team at a time: a second caller, or a
//! job that asks for a team from inside one, gets a team of one and runs inline, so
//! there is no waiting and no deadlock) and wakes them: they spin for a while, so the
//! caller's own set-up hides their wake-up and its job starts on every core at once,
//! and after a job they spin a while before they park again, so that the next call
//! of a loop needs no wake-up. [`Team::run`] calls `f(t,
//! barrier)` for every member `t` at once (member 0 is the calling thread) and returns
//! when every member is done, also when one of them panicked (the panic is then
//! resumed on the caller). A stage whose result must not depend on the thread count
//! orders its additions so that it does not (spectra/run.rs).

use std::any::Any;
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Condvar, Mutex, MutexGuard, OnceLock, PoisonError, TryLockError};

/// A job as the helpers see it: its lifetime erased (see [`Team::run`]).
type Job = dyn Fn(usize) + Sync;

/// A pointer to the current job (raw, so that the helpers can hold it between calls).
#[derive(Clone, Copy)]
struct JobPtr(*const Job);

// SAFETY: the pointee is `Sync` (so callable from any thread) and `Team::run` keeps it
// alive until every helper that received the pointer has finished with it.
unsafe impl Send for JobPtr {}

/// What the caller and the helpers share (changed under the lock only).
struct State {
    /// Incremented per job: a helper runs each epoch's job once.
    epoch: u64,
    /// Incremented each time a team is handed out (helpers wake and spin).
    called: u64,
    job: Option<JobPtr>,
    /// Members of the current job (the caller is member 0).
    members: usize,
    /// Helpers waiting on `wake`.
    parked: usize,
    /// The caller waits on `done`.
    waiting: bool,
    /// The first panic of a helper in the current job.
    panic: Option<Box<dyn Any + Send>>,
}

struct Pool {
    /// Held by the team that owns the helpers.
    busy: Mutex<()>,
    state: Mutex<State>,
    wake: Condvar,
    done: Condvar,
    /// `State::epoch` and `State::called`, for spinning without the lock.
    epoch: AtomicU64,
    called: AtomicU64,
    /// Helpers still inside the current job (changed under the lock).
    running: AtomicUsize,
}

/// Spins (a `pause` is about 50 ns here) before a waiting helper parks: about 0.2 ms.
const SPINS: u32 = 1 << 12;

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // Nothing runs user code while holding these locks, so a poisoned one is intact.
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The pool; its helpers (one per core beyond the first) start on first use.
fn pool() -> &'static Pool {
    static POOL: OnceLock<Pool> = OnceLock::new();
    static STARTED: OnceLock<()> = OnceLock::new();
    let p = POOL.get_or_init(|| Pool {
        busy: Mutex::new(()),
        state: Mutex::new(State {
            epoch: 0,
            called: 0,
            job: None,
            members: 0,
            parked: 0,
            waiting: false,
            panic: None,
        }),
        wake: Condvar::new(),
        done: Condvar::new(),
        epoch: AtomicU64::new(0),
        called: AtomicU64::new(0),
        running: AtomicUsize::new(0),
    });
    STARTED.get_or_init(|| start_helpers(p));
    p
}

/// The number of helpers that started.
static HELPERS: AtomicUsize = AtomicUsize::new(0);

fn start_helpers(p: &'static Pool) {
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    for i in 1..cores.min(64) {
        let spawned = std::thread::Builder::new()
            .name(format!("sysid-par-{i}"))
            .spawn(move || helper(p, i));
        if spawned.is_err() {
            break;
        }
        HELPERS.store(i, Ordering::Release);
    }
}

/// Helper `i` (member `i` of every team that has more than `i` members). It spins
/// (about [`SPINS`]) after each job and each wake-up before it parks again, so that a
/// job that follows soon (the next call of a loop) needs no wake-up: a futex wake
/// costs the caller about 30 us on the 2-core VM.
fn helper(p: &Pool, i: usize) {
    let (mut seen, mut called) = (0u64, 0u64);
    loop {
        let mut spins = 0;
        while p.epoch.load(Ordering::Acquire) == seen && spins < SPINS {
            let c = p.called.load(Ordering::Acquire);
            if c != called {
                // A team was handed out: wait for its job afresh.
                called = c;
                spins = 0;
            }
            spins += 1;
            std::hint::spin_loop();
        }
        let job = {
            let mut s = lock(&p.state);
            if s.epoch == seen {
                while s.epoch == seen && s.called == called {
                    s.parked += 1;
                    s = p.wake.wait(s).unwrap_or_else(PoisonError::into_inner);
                    s.parked -= 1;
                }
                called = s.called;
                if s.epoch == seen {
                    continue;
                }
            }
            seen = s.epoch;
            if i < s.members { s.job } else { None }
        };
        let Some(JobPtr(f)) = job else { continue };
        // SAFETY: `Team::run` set this job for this epoch with `running` counting this
        // helper, and does not return (nor unwind) before `running` is back to zero,
        // which happens below, after the last use of `f`.
        let r = catch_unwind(AssertUnwindSafe(|| unsafe { (*f)(i) }));
        let waiting = {
            let mut s = lock(&p.state);
            if let Err(e) = r {
                s.panic.get_or_insert(e);
            }
            p.running.fetch_sub(1, Ordering::AcqRel) == 1 && s.waiting
        };
        if waiting {
            p.done.notify_all();
        }
    }
}

/// The threads of one call: the caller and (if the pool was free) the helpers.
pub(crate) struct Team {
    members: usize,
    /// The pool's, when it has helpers in the team.
    pool: Option<(&'static Pool, MutexGuard<'static, ()>)>,
    /// Tests: members on threads spawned per run (any count, pool or not).
    #[cfg(test)]
    scoped: bool,
}

/// A team of at most `max` threads (at least one: the caller); its helpers are woken
/// now, so ask for the team before the set-up its job needs.
pub(crate) fn team(max: usize) -> Team {
    if max <= 1 {
        return Team::alone();
    }
    let p = pool();
    let helpers = HELPERS.load(Ordering::Acquire);
    if helpers == 0 {
        return Team::alone();
    }
    let busy = match p.busy.try_lock() {
        Ok(g) => g,
        Err(TryLockError::Poisoned(e)) => e.into_inner(),
        Err(TryLockError::WouldBlock) => return Team::alone(),
    };
    let parked = {
        let mut s = lock(&p.state);
        s.called += 1;
        p.called.store(s.called, Ordering::Release);
        s.parked > 0
    };
    // (Notified after the unlock, so that a woken helper does not block on the lock.)
    if parked {
        p.wake.notify_all();
    }
    Team::of(max.min(helpers + 1), Some((p, busy)))
}

impl Team {
    fn of(members: usize, pool: Option<(&'static Pool, MutexGuard<'static, ()>)>) -> Team {
        Team {
            members: members.max(1),
            pool,
            #[cfg(test)]
            scoped: false,
        }
    }

    /// The caller alone.
    pub(crate) fn alone() -> Team {
        Team::of(1, None)
    }

    /// Tests: `members` threads spawned per [`Team::run`] (the calling thread is
    /// member 0), whatever the pool's size.
    #[cfg(test)]
    pub(crate) fn scoped(members: usize) -> Team {
        Team {
            scoped: true,
            ..Team::of(members, None)
        }
    }

    /// Members of the team (1 ..= the `max` asked for).
    pub(crate) fn members(&self) -> usize {
        self.members
    }

    /// At most `max` members take part from here on (at least one).
    pub(crate) fn shrink(&mut self, max: usize) {
        self.members = self.members.min(max).max(1);
    }

    /// Call `f(t, barrier)` on every member `t` at once, `barrier` shared by them;
    /// returns when every call has returned. A panic in any member breaks the barrier
    /// (the others panic out of their next wait instead of waiting for ever) and is
    /// resumed here once every member is done.
    pub(crate) fn run<F: Fn(usize, &Barrier) + Sync>(&self, f: F) {
        let barrier = Barrier::new(self.members);
        let call = |t: usize| {
            if let Err(e) = catch_unwind(AssertUnwindSafe(|| f(t, &barrier))) {
                barrier.broken.store(true, Ordering::Release);
                resume_unwind(e);
            }
        };
        #[cfg(test)]
        if self.scoped && self.members > 1 {
            return std::thread::scope(|scope| {
                for t in 1..self.members {
                    let call = &call;
                    scope.spawn(move || call(t));
                }
                call(0);
            });
        }
        let Some(p) = self
            .pool
            .as_ref()
            .map(|(p, _busy)| *p)
            .filter(|_| self.members > 1)
        else {
            return call(0);
        };
        let job: &(dyn Fn(usize) + Sync + '_) = &call;
        // SAFETY: only the lifetime is erased (same fat pointer). The helpers use the
        // pointer between receiving it and decrementing `running`; this function does
        // not return or unwind before `running` is zero (member 0's panic is caught
        // and resumed after the wait, and the wait itself does not panic), so `call`
        // and everything it borrows outlive every use.
        let job: *const Job =
            unsafe { std::mem::transmute::<*const (dyn Fn(usize) + Sync + '_), *const Job>(job) };
        let parked = {
            let mut s = lock(&p.state);
            s.epoch += 1;
            s.job = Some(JobPtr(job));
            s.members = self.members;
            s.panic = None;
            p.running.store(self.members - 1, Ordering::Release);
            p.epoch.store(s.epoch, Ordering::Release);
            s.parked > 0
        };
        if parked {
            p.wake.notify_all();
        }
        let mine = catch_unwind(AssertUnwindSafe(|| call(0)));
        let mut spins = 0;
        while p.running.load(Ordering::Acquire) > 0 && spins < SPINS {
            spins += 1;
            std::hint::spin_loop();
        }
        let theirs = {
            let mut s = lock(&p.state);
            while p.running.load(Ordering::Acquire) > 0 {
                s.waiting = true;
                s = p.done.wait(s).unwrap_or_else(PoisonError::into_inner);
            }
            s.waiting = false;
            s.job = None;
            s.panic.take()
        };
        if let Err(e) = mine {
            resume_unwind(e);
        }
        if let Some(e) = theirs {
            resume_unwind(e);
        }
    }
}

/// A reusable barrier for the members of one [`Team::run`]: they spin (the team runs on
/// cores of its own, and the waits are short), yielding after a while.
pub(crate) struct Barrier {
    members: usize,
    arrived: AtomicUsize,
    generation: AtomicUsize,
    broken: AtomicBool,
}

impl Barrier {
    pub(crate) fn new(members: usize) -> Barrier {
        Barrier {
            members,
            arrived: AtomicUsize::new(0),
            generation: AtomicUsize::new(0),
            broken: AtomicBool::new(false),
        }
    }

    /// Wait until every member has arrived (what each wrote before is then visible to
    /// all). Panics if another member panicked.
    pub(crate) fn wait(&self) {
        let g = self.generation.load(Ordering::Acquire);
        if self.arrived.fetch_add(1, Ordering::AcqRel) + 1 == self.members {
            self.arrived.store(0, Ordering::Relaxed);
            self.generation.fetch_add(1, Ordering::AcqRel);
            return;
        }
        let mut spins = 0u32;
        while self.generation.load(Ordering::Acquire) == g {
            self.check();
            spins += 1;
            if spins < 1 << 10 {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
    }
}

impl Barrier {
    /// Panics if another member panicked (for members waiting on each other outside
    /// [`Barrier::wait`]).
    pub(crate) fn check(&self) {
        assert!(
            !self.broken.load(Ordering::Acquire),
            "another member of the team panicked"
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_member_runs_once_and_sees_the_others_after_the_barrier() {
        for max in [1, 2, 3, 8] {
            let t = team(max);
            let n = t.members();
            assert!((1..=max).contains(&n));
            let hits: Vec<AtomicUsize> = (0..n).map(|_| AtomicUsize::new(0)).collect();
            let seen = AtomicUsize::new(0);
            for _ in 0..50 {
                t.run(|i, b| {
                    hits[i].fetch_add(1, Ordering::Relaxed);
                    b.wait();
                    // Every member's increment of this round is visible here.
                    let all: usize = hits.iter().map(|h| h.load(Ordering::Relaxed)).sum();
                    seen.fetch_max(all, Ordering::Relaxed);
                    b.wait();
                });
            }
            assert!(hits.iter().all(|h| h.load(Ordering::Relaxed) == 50));
            assert_eq!(seen.load(Ordering::Relaxed), 50 * n);
        }
    }

    #[test]
    fn a_second_team_while_one_is_out_runs_inline() {
        let outer = team(2);
        let inner_members = AtomicUsize::new(0);
        outer.run(|i, _| {
            if i == 0 {
                let inner = team(2);
                inner_members.store(inner.members(), Ordering::Relaxed);
                inner.run(|j, b| {
                    assert_eq!(j, 0);
                    b.wait();
                });
            }
        });
        // (The pool may be out to another test: then the outer team is the one of one.)
        if outer.members() > 1 {
            assert_eq!(inner_members.load(Ordering::Relaxed), 1);
        } else {
            assert!(inner_members.load(Ordering::Relaxed) >= 1);
        }
    }

    #[test]
    fn a_panic_in_any_member_reaches_the_caller_after_all_are_done() {
        // The borrowed data must outlive every member: each one touches it after the
        // barrier broke (or after the panic) and before `run` returns.
        for bad in [0, 1] {
            let t = team(2);
            let n = t.members();
            let touched = AtomicUsize::new(0);
            let r = catch_unwind(AssertUnwindSafe(|| {
                t.run(|i, b| {
                    let _count = Touch(&touched);
                    if i == bad % n {
                        panic!("member {i} fails");
                    }
                    b.wait();
                })
            }));
            assert!(r.is_err(), "the panic of member {bad} was lost");
            assert_eq!(touched.load(Ordering::Relaxed), n);
            // The pool still works afterwards.
            let ok = AtomicUsize::new(0);
            t.run(|_, b| {
                b.wait();
                ok.fetch_add(1, Ordering::Relaxed);
            });
            assert_eq!(ok.load(Ordering::Relaxed), n);
        }
    }

    /// Counts when dropped (also while unwinding).
    struct Touch<'a>(&'a AtomicUsize);

    impl Drop for Touch<'_> {
        fn drop(&mut self) {
            self.0.fetch_add(1, Ordering::Relaxed);
        }
    }
}
