//! The decisions of the identification procedure, each a small pure function: the
//! default Welch segment length, the delay check's choice of delay, and the choice
//! between candidates.

use crate::model::Structure;

/// The thesis's Welch segment length (8192 samples: 6.1 Hz bins at 50 kHz, thesis
/// 3.1.2).
pub const DEFAULT_NPERSEG: usize = 8192;

/// Half-overlapping Welch segments the default segment length keeps at least.
pub const MIN_SEGMENTS: usize = 32;

/// The shortest segment the default halves down to.
pub const MIN_NPERSEG: usize = 64;

/// Fits this close (percentage points of Eq 3.13) count as a tie, in the delay check
/// and in the choice between candidates.
pub const FIT_TIE_POINTS: f64 = 0.01;

/// The default Welch segment length for a record of `samples` samples:
/// [`DEFAULT_NPERSEG`], halved (not below [`MIN_NPERSEG`]) while the record holds
/// fewer than about [`MIN_SEGMENTS`] half-overlapping segments of it. Fewer segments
/// make the H1 and coherence estimates too noisy for the fits (and the coherence
/// biased towards 1).
pub fn default_nperseg(samples: usize) -> usize {
    let mut n = DEFAULT_NPERSEG;
    while n > MIN_NPERSEG && n * MIN_SEGMENTS / 2 > samples {
        n /= 2;
    }
    n
}

/// The delay the check keeps, from the IV estimates' validation fits `(nk, fit %)` in
/// ascending `nk` (the scan's delay `scan_nk` and its neighbours; delays whose estimate
/// failed are left out).
///
/// The best fit wins, except that the scan's delay wins ties within
/// [`FIT_TIE_POINTS`]: a neighbour must beat it by more than that, and it beats a
/// neighbour by reaching within that of it. With no fit at all the scan's delay stays.
pub fn delay_check_choice(scan_nk: usize, fits: &[(usize, f64)]) -> usize {
    let mut best: Option<(f64, usize)> = None;
    for &(k, f) in fits {
        let better = match best {
            None => true,
            Some((bf, bk)) if bk == scan_nk => f > bf + FIT_TIE_POINTS,
            Some((bf, _)) => f > bf || (k == scan_nk && f >= bf - FIT_TIE_POINTS),
        };
        if better {
            best = Some((f, k));
        }
    }
    best.map_or(scan_nk, |b| b.1)
}

/// How [`choose`] decided.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Choice {
    /// The candidate to report.
    pub pick: usize,
    /// The candidate with the best fit (the first of equal ones); differs from
    /// `pick` when the tie rule decided.
    pub best_fit: usize,
}

/// How full a structure's noise model is: BJ, then ARMAX, then OE, then ARX.
fn noise_rank(s: Structure) -> u8 {
    match s {
        Structure::Bj => 3,
        Structure::Armax => 2,
        Structure::Oe => 1,
        Structure::Arx => 0,
    }
}

/// The candidate to report among `(fit %, structure)`: the best fit, except that among
/// fits within [`FIT_TIE_POINTS`] of it the structure with the fuller noise model is
/// preferred (BJ, then ARMAX, then OE, then ARX; the earlier of equal structures): it
/// predicts as well and also describes the disturbance. `None` for no candidates.
pub fn choose(fits: &[(f64, Structure)]) -> Option<Choice> {
    let with: Vec<(f64, Structure, usize)> = fits.iter().map(|&(f, s)| (f, s, 0)).collect();
    choose_parsimonious(&with)
}

/// [`choose`] among `(fit %, structure, parameters)`, where among the tied fits of the
/// fullest noise model the fewest parameters win (the same fit at the scan's order 6
/// and the thesis's order 4 goes to order 4: the extra pole-zero pair cancels).
pub fn choose_parsimonious(fits: &[(f64, Structure, usize)]) -> Option<Choice> {
    let top = fits.iter().map(|f| f.0).reduce(f64::max)?;
    let best_fit = fits.iter().position(|f| f.0 == top)?;
    let pick = fits
        .iter()
        .enumerate()
        .filter(|(_, f)| f.0 >= top - FIT_TIE_POINTS)
        .max_by_key(|(i, f)| {
            (
                noise_rank(f.1),
                std::cmp::Reverse(f.2),
                std::cmp::Reverse(*i),
            )
        })
        .map(|(i, _)| i)?;
    Some(Choice { pick, best_fit })
}

/// [`choose_parsimonious`] among `(fit %, structure, parameters, minimal)`, with the
/// candidates that are not minimal (their extra pole-zero pair cancels:
/// [`crate::pem::minimal`]) passed over when a minimal one fits within
/// [`FIT_TIE_POINTS`] of them or better: the lower-order form fits as well, and the
/// printed fit of the larger model is where its minimisation stopped on a flat
/// valley. A model that is not minimal but fits better than every minimal one by more
/// than the tie stays in the choice (the lower-order fits then found a worse minimum).
/// The indices are into `fits`.
pub fn choose_minimal(fits: &[(f64, Structure, usize, bool)]) -> Option<Choice> {
    let best_minimal = fits
        .iter()
        .filter(|f| f.3)
        .map(|f| f.0)
        .fold(f64::NEG_INFINITY, f64::max);
    let eligible: Vec<usize> = (0..fits.len())
        .filter(|&i| fits[i].3 || fits[i].0 > best_minimal + FIT_TIE_POINTS)
        .collect();
    let sub: Vec<(f64, Structure, usize)> = eligible
        .iter()
        .map(|&i| (fits[i].0, fits[i].1, fits[i].2))
        .collect();
    choose_parsimonious(&sub).map(|c| Choice {
        pick: eligible[c.pick],
        best_fit: eligible[c.best_fit],
    })
}

/// Longest estimation record (samples) on which OE and BJ are minimised from several
/// initial models. Local minima are a short record's problem: on a lightly damped
/// record of a few thousand samples the IV start can end in one (75.8 % where the true
/// model reaches 95.9 %, `procedure::tests`), while on the thesis's 2^19 samples every
/// start reaches the same minimum (the report lists them) and each extra start costs a
/// whole prediction-error fit (identify of the shipped records: 0.55 s with one start,
/// 4.7 s with three).
pub const MULTI_START_MAX_SAMPLES: usize = 1 << 16;

/// Whether the procedure starts OE/BJ from several models: asked for, and the
/// estimation record is at most [`MULTI_START_MAX_SAMPLES`] long.
pub fn multi_start(asked: bool, samples: usize) -> bool {
    asked && samples <= MULTI_START_MAX_SAMPLES
}

#[cfg(test)]
mod tests {
    use super::*;
    use Structure::{Armax, Arx, Bj, Oe};

    #[test]
    fn segment_length_keeps_about_32_segments() {
        // 8192 * 32 / 2 = 131072 samples keep the thesis's 8192.
        assert_eq!(default_nperseg(1 << 19), 8192);
        assert_eq!(default_nperseg(131_072), 8192);
        assert_eq!(default_nperseg(131_071), 4096);
        // The shipped step record (25000 samples): 1024 * 16 = 16384 <= 25000 < 32768.
        assert_eq!(default_nperseg(25_000), 1024);
        assert_eq!(default_nperseg(16_384), 1024);
        assert_eq!(default_nperseg(16_383), 512);
        // Never below 64, however short the record.
        assert_eq!(default_nperseg(100), 64);
        assert_eq!(default_nperseg(0), 64);
    }

    #[test]
    fn delay_check_keeps_the_best_fit() {
        assert_eq!(delay_check_choice(5, &[(4, 10.0), (5, 20.0), (6, 30.0)]), 6);
        assert_eq!(delay_check_choice(5, &[(4, 30.0), (5, 20.0), (6, 10.0)]), 4);
        assert_eq!(delay_check_choice(5, &[(4, 10.0), (5, 30.0), (6, 20.0)]), 5);
    }

    #[test]
    fn delay_check_ties_go_to_the_scan() {
        // Within 0.01 points either side of the scan's delay: the scan wins.
        assert_eq!(
            delay_check_choice(5, &[(4, 20.005), (5, 20.0), (6, 19.0)]),
            5
        );
        assert_eq!(
            delay_check_choice(5, &[(4, 19.0), (5, 20.0), (6, 20.009)]),
            5
        );
        // The scan's delay after a better neighbour: within 0.01 below it still ties.
        assert_eq!(delay_check_choice(5, &[(4, 20.0), (5, 19.995)]), 5);
        assert_eq!(delay_check_choice(5, &[(4, 20.0), (5, 19.98)]), 4);
        // More than 0.01 better: the neighbour wins.
        assert_eq!(
            delay_check_choice(5, &[(4, 19.0), (5, 20.0), (6, 20.02)]),
            6
        );
        assert_eq!(delay_check_choice(5, &[(4, 20.02), (5, 20.0)]), 4);
        // Neighbours beating the scan's delay by far, equal to each other: the first.
        assert_eq!(
            delay_check_choice(5, &[(4, 17.49), (5, 4.16), (6, 17.49)]),
            4
        );
    }

    #[test]
    fn delay_check_without_fits_keeps_the_scan() {
        assert_eq!(delay_check_choice(3, &[]), 3);
        // Only a neighbour could be estimated: it is taken.
        assert_eq!(delay_check_choice(3, &[(4, 1.0)]), 4);
    }

    #[test]
    fn choice_is_the_best_fit_outside_a_tie() {
        let c = choose(&[(50.0, Arx), (60.0, Oe), (55.0, Bj)]).unwrap();
        assert_eq!(
            c,
            Choice {
                pick: 1,
                best_fit: 1
            }
        );
    }

    #[test]
    fn ties_go_to_the_fuller_noise_model() {
        // The shipped step record: OE 17.5009 %, BJ 17.5005 % (within 0.01): BJ.
        let c = choose(&[(17.47, Arx), (17.5009, Oe), (17.5005, Bj)]).unwrap();
        assert_eq!(
            c,
            Choice {
                pick: 2,
                best_fit: 1
            }
        );
        // BJ over ARMAX over OE over ARX.
        assert_eq!(choose(&[(1.0, Arx), (1.0, Oe)]).unwrap().pick, 1);
        assert_eq!(choose(&[(1.0, Armax), (1.0, Oe)]).unwrap().pick, 0);
        assert_eq!(choose(&[(1.0, Armax), (1.0, Bj)]).unwrap().pick, 1);
        // Outside the tie (0.02 points) the better fit stays.
        assert_eq!(choose(&[(17.52, Oe), (17.50, Bj)]).unwrap().pick, 0);
        // Equal structures: the earlier one.
        assert_eq!(choose(&[(1.0, Bj), (1.0, Bj)]).unwrap().pick, 0);
    }

    #[test]
    fn no_candidates_no_choice() {
        assert_eq!(choose(&[]), None);
        // Equal fits of one structure: the fewer parameters.
        let c = choose_parsimonious(&[(82.21, Bj, 14), (82.2101, Oe, 12), (82.205, Bj, 10)]);
        assert_eq!(c.unwrap().pick, 2);
        let c = choose_parsimonious(&[(95.0, Oe, 12), (78.0, Oe, 8)]);
        assert_eq!(c.unwrap().pick, 0);
    }

    #[test]
    fn candidates_that_are_not_minimal_are_passed_over() {
        // The shipped records: OE [6 6 1] and BJ [6 1 1 6 1] stop on their cancelling
        // pair; the tie is then between the [4 4] fits, indices into the whole list.
        let fits = [
            (39.84, Arx, 12, true),
            (82.2139, Oe, 12, false),
            (82.2140, Bj, 14, false),
            (17.96, Arx, 8, true),
            (82.21394, Oe, 8, true),
            (82.21391, Bj, 10, true),
        ];
        let c = choose_minimal(&fits).unwrap();
        assert_eq!(
            c,
            Choice {
                pick: 5,
                best_fit: 4
            }
        );
        // Passed over when a minimal fit is within the tie, or better.
        let c = choose_minimal(&[(80.009, Oe, 12, false), (80.0, Oe, 8, true)]).unwrap();
        assert_eq!(
            c,
            Choice {
                pick: 1,
                best_fit: 1
            }
        );
        // A non-minimal fit better than every minimal one by more than the tie stays:
        // the lower-order fits found a worse minimum.
        let c = choose_minimal(&[(90.0, Oe, 12, false), (80.0, Oe, 8, true)]).unwrap();
        assert_eq!(
            c,
            Choice {
                pick: 0,
                best_fit: 0
            }
        );
        // With no minimal candidate at all, the rule is choose_parsimonious's.
        let c = choose_minimal(&[(90.0, Oe, 12, false), (80.0, Bj, 14, false)]).unwrap();
        assert_eq!(
            c,
            Choice {
                pick: 0,
                best_fit: 0
            }
        );
        assert_eq!(choose_minimal(&[]), None);
    }
}
