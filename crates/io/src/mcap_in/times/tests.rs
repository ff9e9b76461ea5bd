use super::*;
use plant::signal::Rng;

/// The rate as it was computed before the histogram (every step in a Vec, the median
/// selected in a sorted copy): the reference the fast path must equal, bit for bit and
/// message for message.
fn sorted_reference(t: &[u64], counts: &[u32], meta_hz: Option<f64>) -> Result<f64, String> {
    let n_of = |k: usize| counts.get(k).map_or(1.0, |&c| c as f64);
    if t.len() < 2 {
        return match meta_hz {
            Some(r) => Ok(r),
            None => Err(format!(
                "only {} message(s) and no sample_rate_hz in the channel metadata: cannot tell the sample rate",
                t.len()
            )),
        };
    }
    let mut step = Vec::with_capacity(t.len() - 1);
    for k in 0..t.len() - 1 {
        if t[k + 1] <= t[k] {
            return Err(format!(
                "log times do not increase at message {} ({} ns after {} ns)",
                k + 1,
                t[k + 1],
                t[k]
            ));
        }
        step.push((t[k + 1] - t[k]) as f64 / n_of(k));
    }
    let mut sorted = step.clone();
    let mid = sorted.len() / 2;
    let med = *sorted.select_nth_unstable_by(mid, f64::total_cmp).1;
    if let Some(k) = step.iter().position(|&x| (x - med).abs() > 0.25 * med) {
        let dt = t[k + 1] - t[k];
        return Err(if counts.is_empty() {
            format!(
                "non-uniform time stamps: step {dt} ns after message {k} (log time {} ns), the median step is {med} ns",
                t[k]
            )
        } else {
            format!(
                "non-uniform time stamps: step {dt} ns after message {k} (log time {} ns) of {} samples, the median is {med} ns per sample",
                t[k],
                n_of(k)
            )
        });
    }
    let samples: f64 = (0..t.len() - 1).map(n_of).sum();
    let from_times = 1e9 * samples / (t[t.len() - 1] - t[0]) as f64;
    match meta_hz {
        Some(r) if (from_times - r).abs() > 0.01 * r => Err(format!(
            "the channel metadata says sample_rate_hz = {r}, the log times say {from_times:.3} Hz"
        )),
        Some(r) => Ok(r),
        None => Ok(from_times),
    }
}

/// `n` log times from `t0` ns, `step` ns apart with a jitter of up to `jitter` ns.
fn jittered(g: &mut Rng, n: usize, t0: u64, step: u64, jitter: u64) -> Vec<u64> {
    (0..n as u64)
        .map(|k| t0 + k * step + g.next_u64() % (jitter + 1))
        .collect()
}

fn same(a: &Result<f64, String>, b: &Result<f64, String>) -> bool {
    match (a, b) {
        (Ok(x), Ok(y)) => x.to_bits() == y.to_bits(),
        (Err(x), Err(y)) => x == y,
        _ => false,
    }
}

#[test]
fn rate_from_uniform_times_and_blocks() {
    let t: Vec<u64> = (0..100).map(|k| 20_000 * k).collect();
    assert_eq!(rate_from_times(&t, &[], None).unwrap(), 50_000.0);
    // Jitter under 25 % of a step is accepted; the rate is the span's.
    let mut j = t.clone();
    j[50] += 1_500;
    assert!((rate_from_times(&j, &[], None).unwrap() - 50_000.0).abs() < 1e-6);
    // Blocks of 256 samples logged at their first sample.
    let tb: Vec<u64> = (0..10).map(|k| 256 * 20_000 * k).collect();
    let c = vec![256u32; 10];
    assert_eq!(rate_from_times(&tb, &c, None).unwrap(), 50_000.0);
    assert_eq!(rate_from_times(&tb, &c, Some(50_000.0)).unwrap(), 50_000.0);
    // One message is enough with a metadata rate, not without.
    assert_eq!(rate_from_times(&tb[..1], &c, Some(1e3)).unwrap(), 1e3);
    assert!(rate_from_times(&tb[..1], &c, None).is_err());
}

#[test]
fn gaps_reversals_and_a_wrong_metadata_rate_are_errors() {
    let mut t: Vec<u64> = (0..100).map(|k| 20_000 * k).collect();
    let e = rate_from_times(&t, &[], Some(48_000.0)).unwrap_err();
    assert!(e.contains("metadata"), "{e}");
    t[60..].iter_mut().for_each(|x| *x += 20_000); // a dropped sample
    let e = rate_from_times(&t, &[], None).unwrap_err();
    assert!(e.contains("non-uniform") && e.contains("message 59"), "{e}");
    t[10] = t[9];
    let e = rate_from_times(&t, &[], None).unwrap_err();
    assert!(e.contains("do not increase at message 10"), "{e}");
    let tb = [0, 5_120_000, 15_360_000];
    let e = rate_from_times(&tb, &[256, 256, 256], None).unwrap_err();
    assert!(e.contains("of 256 samples"), "{e}");
}

#[test]
fn the_histogram_median_is_the_sorted_steps_middle_element() {
    let mut g = Rng::new(18);
    for case in 0..400 {
        let n = 2 + (g.next_u64() % 3000) as usize;
        let step = [20_000, 1_000_000, 1_000, 37, 3][case % 5];
        let jitter = [0, 1, step / 10, step / 3, step][case / 5 % 5];
        let t = jittered(&mut g, n, 1_700_000_000_000_000_000, step, jitter);
        let (lo, hi) = t
            .windows(2)
            .map(|w| w[1] - w[0])
            .fold((u64::MAX, 0), |(a, b), d| (a.min(d), b.max(d)));
        let mut sorted: Vec<u64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        sorted.sort_unstable();
        let want = sorted[sorted.len() / 2];
        assert_eq!(median_step(&t, lo, hi), want, "case {case}");
        let s = scan(&t);
        if s.up {
            assert_eq!((s.lo, s.hi), (lo, hi), "case {case}");
            assert!(s.median.is_none_or(|m| m == want), "case {case}");
        }
        let meta = (case % 7 == 0).then_some(1e9 / step as f64);
        assert!(
            same(
                &rate_from_times(&t, &[], meta),
                &sorted_reference(&t, &[], meta)
            ),
            "case {case}: {:?} vs {:?}",
            rate_from_times(&t, &[], meta),
            sorted_reference(&t, &[], meta)
        );
    }
}

#[test]
fn wide_steps_fall_back_to_selection_with_the_same_numbers_and_messages() {
    let mut g = Rng::new(19);
    // Ranges wider than the histogram (and wider than the steps are many).
    let mut wide = jittered(&mut g, 5000, 0, 1 << 40, 1 << 36);
    assert!(wide.windows(2).any(|w| w[1] - w[0] > HIST_MAX));
    let (lo, hi) = wide
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold((u64::MAX, 0), |(a, b), d| (a.min(d), b.max(d)));
    let mut sorted: Vec<u64> = wide.windows(2).map(|w| w[1] - w[0]).collect();
    sorted.sort_unstable();
    assert_eq!(median_step(&wide, lo, hi), sorted[sorted.len() / 2]);
    let r = rate_from_times(&wide, &[], None);
    assert!(r.is_ok() && same(&r, &sorted_reference(&wide, &[], None)));
    // A few stamps with a range over their count: no histogram, the same median.
    let few = [0, 10, 5_000, 5_010];
    assert_eq!(median_step(&few, 10, 4990), 10);
    assert!(same(
        &rate_from_times(&few, &[], None),
        &sorted_reference(&few, &[], None)
    ));
    // A dropped message, a stall, a reversal and a doubled stamp anywhere, in narrow
    // and wide ranges: the first of them is named, as the sort named it.
    for case in 0..300 {
        let n = 3 + (g.next_u64() % 2000) as usize;
        let step = if case % 2 == 0 { 20_000 } else { 1 << 40 };
        let mut t = jittered(&mut g, n, 5_000_000, step, step / 20);
        let at = 1 + (g.next_u64() as usize % (n - 1));
        match case % 4 {
            0 => t[at..].iter_mut().for_each(|x| *x += step),
            1 => t[at..].iter_mut().for_each(|x| *x += 40 * step),
            2 => t[at] = t[at - 1],
            _ => t[at] = t[at - 1] - 1,
        }
        let (a, b) = (
            rate_from_times(&t, &[], None),
            sorted_reference(&t, &[], None),
        );
        assert!(same(&a, &b), "case {case}: {a:?} vs {b:?}");
    }
    // A first step far from the others: the median is outside the window counted
    // around it, and found by the second pass; one inside, with steps outside.
    let cases = [
        (900_000u64, 20_000, 200_000usize),
        (20, 1_000_000, 200_000),
        (20_010, 20_000, 100_001),
    ];
    for (first, step, n) in cases {
        let mut t = jittered(&mut g, n, 1 << 40, step, 300);
        let shift = (first + t[0]).wrapping_sub(t[1]);
        t[1..].iter_mut().for_each(|x| *x = x.wrapping_add(shift));
        t[n / 3..].iter_mut().for_each(|x| *x += 1 << 20);
        assert_eq!(t[1] - t[0], first);
        let s = scan(&t);
        let mut sorted: Vec<u64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        sorted.sort_unstable();
        let want = sorted[sorted.len() / 2];
        assert_eq!(s.median.is_some(), first == 20_010, "first step {first}");
        assert_eq!(s.median.unwrap_or(want), want);
        assert_eq!(median_step(&t, s.lo, s.hi), want);
        let (a, b) = (
            rate_from_times(&t, &[], None),
            sorted_reference(&t, &[], None),
        );
        assert!(same(&a, &b) && a.is_err(), "{a:?} vs {b:?}");
    }
    // Messages holding several samples each still take the sorted path.
    let tb: Vec<u64> = (0..50).map(|k| 256 * 20_000 * k + k % 3).collect();
    let c = vec![256u32; 50];
    assert!(same(
        &rate_from_times(&tb, &c, None),
        &sorted_reference(&tb, &c, None)
    ));
    wide[10] = wide[9];
    assert!(same(
        &rate_from_times(&wide, &[], None),
        &sorted_reference(&wide, &[], None)
    ));
}
