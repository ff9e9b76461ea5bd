//! The loop-independent signals of the blocked loop that cost libm calls: the
//! disturbance's sine, the filtered sensor noise and the amplifier noise's share of the
//! position (a logarithm and a sine-cosine per pair of normals). On a long run with any
//! of them, they are made on a second thread, chunk by chunk, while the loop runs; the
//! values are the same as made in line (each seeded stream drawn in the same order by
//! one thread).

use std::sync::mpsc::{Receiver, SyncSender, sync_channel};

use plant::signal::{Iir, Rng};

use super::amplifier::AmplifierDraw;

/// Samples per chunk (two columns of 32 kB).
pub(super) const CHUNK: usize = 4096;

/// A run shorter than this makes its inputs in line (a thread costs tens of us).
const THREADED_FROM: usize = 4 * CHUNK;

/// One chunk: the disturbance (`+0` without one, as `general_loop` adds it), the
/// filtered noise and the amplifier noise (each empty without it).
#[derive(Default)]
pub(super) struct Chunk {
    pub(super) d: Vec<f64>,
    pub(super) noise: Vec<f64>,
    pub(super) amp: Vec<f64>,
}

/// What makes the chunks: the disturbance `(w, a, phase)`, the noise `(sd, C/D)` and the
/// generator after the disturbance's draws.
pub(super) struct Maker {
    pub(super) dist: Option<(f64, f64, f64)>,
    pub(super) noise: Option<(f64, Iir)>,
    pub(super) rng: Rng,
    pub(super) ts_s: f64,
    pub(super) n: usize,
    /// The amplifier noise's draw (its own stream).
    amp: Option<Box<AmplifierDraw>>,
    /// Samples made so far.
    k0: usize,
}

impl Maker {
    pub(super) fn new(
        dist: Option<(f64, f64, f64)>,
        noise: Option<(f64, Iir)>,
        rng: Rng,
        ts_s: f64,
        n: usize,
    ) -> Maker {
        Maker {
            dist,
            noise,
            rng,
            ts_s,
            n,
            amp: None,
            k0: 0,
        }
    }

    /// The same, drawing the amplifier noise too.
    pub(super) fn with_amplifier(self, amp: Option<AmplifierDraw>) -> Maker {
        Maker {
            amp: amp.map(Box::new),
            ..self
        }
    }

    /// Fill `c` with the next chunk; false when the run is done.
    fn next(&mut self, c: &mut Chunk) -> bool {
        let len = CHUNK.min(self.n - self.k0);
        if len == 0 {
            return false;
        }
        c.d.clear();
        c.noise.clear();
        c.amp.clear();
        let (k0, ts) = (self.k0, self.ts_s);
        c.d.extend((k0..k0 + len).map(|k| {
            let t = k as f64 * ts;
            self.dist.map_or(0.0, |(w, a, ph)| a * (w * t + ph).sin())
        }));
        if let Some((sd_um, iir)) = &mut self.noise {
            let rng = &mut self.rng;
            c.noise
                .extend((0..len).map(|_| iir.step(*sd_um * rng.normal())));
        }
        if let Some(a) = &mut self.amp {
            c.amp.extend((0..len).map(|_| a.next()));
        }
        self.k0 += len;
        true
    }

    /// Whether a second thread pays for itself.
    fn threaded(&self) -> bool {
        (self.dist.is_some() || self.noise.is_some() || self.amp.is_some())
            && self.n >= THREADED_FROM
            && std::thread::available_parallelism().is_ok_and(|p| p.get() > 1)
    }
}

/// Where the loop takes its chunks from.
pub(super) enum Source {
    /// Made in line when asked.
    Inline(Maker, Chunk),
    /// Made by the thread; used chunks go back to it.
    Thread(Receiver<Chunk>, SyncSender<Chunk>, Option<Chunk>),
}

impl Source {
    /// Run `body` with the chunks of `maker`, from a second thread when that pays
    /// (scoped: it ends with `body`, early or not).
    pub(super) fn with<T>(maker: Maker, body: impl FnOnce(&mut Source) -> T) -> T {
        if !maker.threaded() {
            return body(&mut Source::Inline(maker, Chunk::default()));
        }
        std::thread::scope(|s| {
            let (tx, rx) = sync_channel::<Chunk>(2);
            let (back_tx, back_rx) = sync_channel::<Chunk>(4);
            let mut maker = maker;
            s.spawn(move || {
                loop {
                    let mut c = back_rx.try_recv().unwrap_or_default();
                    if !maker.next(&mut c) || tx.send(c).is_err() {
                        return;
                    }
                }
            });
            let mut src = Source::Thread(rx, back_tx, None);
            body(&mut src)
            // `src` drops here: the thread's next send fails and it returns.
        })
    }

    /// The next chunk (the loop asks for exactly as many as the run has).
    pub(super) fn next(&mut self) -> &Chunk {
        match self {
            Source::Inline(m, c) => {
                m.next(c);
                c
            }
            Source::Thread(rx, back, held) => {
                if let Some(old) = held.take() {
                    // The thread may have stopped (the run is done): then drop it.
                    let _ = back.try_send(old);
                }
                let c = rx.recv().unwrap_or_default();
                held.insert(c)
            }
        }
    }
}
