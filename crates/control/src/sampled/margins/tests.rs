use super::*;
use crate::pid::{AntiWindup, DerivativeOn};

/// The thesis rig of `analyze`/`tune` by default: A(s) G(s) (Eq 5.2, Eq 3.15), H = -1.
fn rig() -> Ss {
    plant::thesis::plant_eq_5_3().to_ss().unwrap()
}

fn pid(kp: f64, ki: f64, kd: f64) -> Pid {
    Pid {
        kd,
        derivative_on: DerivativeOn::Measurement,
        anti_windup: AntiWindup::Clamping,
        ..Pid::pi(kp, ki)
    }
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

fn figures(c: &Pid) -> SampledMargins {
    sampled_margins(&rig(), -1.0, c, Cut::Error, 20e-6, &GridOptions::default()).unwrap()
}

/// Golden values from tests/crosscheck/sampled_margins.py (numpy/scipy: H Pd in closed
/// form from partial fractions, direct evaluation of L(e^{jwTs}) on 2e6 points with brentq,
/// closed-loop poles from the characteristic polynomial, gains by bisection on max |z|).
struct Golden {
    c: Pid,
    /// (f_hz, phase_margin_deg, delay_margin_s, delay_margin_samples)
    gc: &'static [(f64, f64, f64, f64)],
    /// (f_hz, gain_margin_db)
    pc: &'static [(f64, f64)],
    ms: f64,
    mt: f64,
    max_pole_abs: f64,
    stable: bool,
}

fn golden() -> [(&'static str, Golden); 3] {
    [
        (
            "zn-pi",
            Golden {
                c: pid(0.864, 2894.0, 0.0),
                gc: &[(
                    22.47119392811528,
                    91.97627043844102,
                    0.011369651337800955,
                    568.4825668900477,
                )],
                pc: &[
                    (2465.0482069105674, 3.080565427627873),
                    (3852.575117989912, 75.57257685785417),
                    (8219.919667617743, 12.801342952834606),
                ],
                ms: 3.9191814029451697,
                mt: 3.065411848089389,
                max_pole_abs: 0.9986920444615328,
                stable: true,
            },
        ),
        (
            "ise-pi",
            Golden {
                c: pid(3030.85, 0.10, 0.0),
                gc: &[
                    (
                        3842.2943210773706,
                        -27.892154646690983,
                        0.0002400965973864823,
                        12.004829869324114,
                    ),
                    (
                        3869.771707735724,
                        82.94629210816589,
                        5.954004121394091e-05,
                        2.9770020606970453,
                    ),
                    (
                        20348.576964801043,
                        175.13769600468663,
                        2.3907991249439938e-05,
                        1.1953995624719969,
                    ),
                ],
                pc: &[
                    (2480.60690116451, -65.948125358592),
                    (3851.016436820796, 3.9277533120300028),
                    (8228.719268138508, -58.792630971338184),
                ],
                ms: 3.1069590355034573,
                mt: 2.3699022072075944,
                max_pole_abs: 3.7816624294489314,
                stable: false,
            },
        ),
        (
            "pi-d",
            Golden {
                c: pid(3030.85, 0.10, 0.0165),
                gc: &[
                    (
                        3843.722581033208,
                        -19.050876140225455,
                        0.0002463967884372929,
                        12.319839421864645,
                    ),
                    (
                        3872.6674082079708,
                        89.80916240766715,
                        6.441810495993311e-05,
                        3.2209052479966553,
                    ),
                    (
                        17558.847050790802,
                        167.72252203169978,
                        2.6533398985983922e-05,
                        1.326669949299196,
                    ),
                ],
                pc: &[
                    (3752.9709838558365, -25.199870415868833),
                    (3849.957870208348, 3.284472150650009),
                ],
                ms: 4.02857182579782,
                mt: 3.396585191634824,
                max_pole_abs: 4.111648188438576,
                stable: false,
            },
        ),
    ]
}

#[test]
fn thesis_loops_agree_with_the_independent_script() {
    const TOL: f64 = 1e-6;
    for (name, g) in golden() {
        let m = figures(&g.c);
        assert_eq!(m.gain_crossovers.len(), g.gc.len(), "{name}: {m:#?}");
        for (c, &(f, pm, dm, dms)) in m.gain_crossovers.iter().zip(g.gc) {
            let x = &c.crossover;
            assert!(rel(x.f_hz, f) < TOL, "{name}: gc {} vs {f}", x.f_hz);
            assert!(
                rel(x.phase_margin_deg, pm) < TOL,
                "{name}: pm {x:?} vs {pm}"
            );
            assert!(rel(x.delay_margin_s, dm) < TOL, "{name}: dm {x:?} vs {dm}");
            assert!(rel(c.delay_margin_samples, dms) < TOL, "{name}: {c:?}");
        }
        assert_eq!(m.phase_crossovers.len(), g.pc.len(), "{name}: {m:#?}");
        for (x, &(f, gm)) in m.phase_crossovers.iter().zip(g.pc) {
            assert!(rel(x.f_hz, f) < TOL, "{name}: pc {} vs {f}", x.f_hz);
            assert!(rel(x.gain_margin_db, gm) < TOL, "{name}: gm {x:?} vs {gm}");
        }
        assert!(
            rel(m.ms.value, g.ms) < TOL,
            "{name}: ms {:?} vs {}",
            m.ms,
            g.ms
        );
        assert!(
            rel(m.mt.value, g.mt) < TOL,
            "{name}: mt {:?} vs {}",
            m.mt,
            g.mt
        );
        let cl = &m.closed_loop;
        assert!(rel(cl.max_abs, g.max_pole_abs) < TOL, "{name}: {cl:?}");
        assert_eq!(cl.stable, g.stable, "{name}");
        assert_eq!(m.delay_margin_s.is_some(), g.stable, "{name}");
    }
}

#[test]
fn the_zn_pi_gain_margin_is_the_bisected_gain_factor() {
    // sampled_margins.py: the largest stable gain factor on the ZN-PI loop is 1.425700399768682
    // (bisection on max |z| of the characteristic polynomial) = 3.0806 dB, the GM above.
    let m = figures(&pid(0.864, 2894.0, 0.0));
    let gm = m.gain_margin_db.unwrap();
    assert!(rel(gm, 20.0 * 1.425700399768682f64.log10()) < 1e-6, "{gm}");
    let sl = SampledLoop::new(&rig(), -1.0, &pid(0.864, 2894.0, 0.0), Cut::Error, 20e-6).unwrap();
    let k = bisect_critical_gain(&sl.l_ss().unwrap(), 1.0, 2.0).unwrap();
    assert!(rel(k, 1.425700399768682) < 1e-6, "{k}");
    let c = m
        .root_locus
        .iter()
        .find(|c| c.gain > 1.0)
        .expect("a crossing above K = 1");
    assert!(rel(c.gain, 1.425700399768682) < 1e-6, "{c:?}");
}

#[test]
fn digital_critical_gain_agrees_with_bisection() {
    // sampled_margins.py: P control on H Pd reaches the unit circle at K = 1.5281225210511833,
    // 2480.606901350452 Hz (bisection on max |root| of Dd + K Nd).
    let m = figures(&pid(0.864, 2894.0, 0.0));
    let c = m.critical.unwrap();
    assert!(rel(c.gain, 1.5281225210511833) < 1e-6, "{c:?}");
    assert!(rel(c.f_hz, 2480.606901350452) < 1e-6, "{c:?}");
    assert!(c.residual.unwrap() < 1e-6);
}

#[test]
fn the_law_realised_agrees_with_its_difference_equations() {
    let law = DiscretePid::new(&pid(3030.85, 0.10, 0.0165), 20e-6)
        .unwrap()
        .coefficients();
    for zp in [law.error, law.measurement.unwrap()] {
        let ss = zpoly_ss(&zp, 20e-6).unwrap();
        for w in [0.3, 1.7, 3.0] {
            let z = Complex64::from_polar(1.0, w);
            let (a, b) = (ss.eval(z), eval_zpoly(&zp, z));
            assert!((a - b).norm() < 1e-9 * b.norm(), "{a} {b}");
        }
    }
}

#[test]
fn a_feedthrough_reaches_the_next_measurement() {
    // P = 2 (static gain, D = 2): the loop measures y_k = 2 u_{k-1}, so H P_d = 2 / z.
    let p = Ss::new(
        DMatrix::from_element(1, 1, -1.0),
        DVector::from_element(1, 0.0),
        DVector::from_element(1, 0.0),
        2.0,
        Timebase::Continuous,
    )
    .unwrap();
    let hp = zoh_plant(&p, -1.0, 1e-3).unwrap();
    let z = Complex64::from_polar(1.0, 0.7);
    assert!((hp.eval(z) - (-2.0 / z)).norm() < 1e-12);
}

#[test]
fn the_verdict_names_the_poles_outside() {
    let m = figures(&pid(3030.85, 0.10, 0.0));
    let v = instability(Some(&m.closed_loop), None).unwrap();
    assert!(v.contains("UNSTABLE") && v.contains("3.78166"), "{v}");
    let ok = figures(&pid(0.864, 2894.0, 0.0));
    assert_eq!(instability(Some(&ok.closed_loop), None), None);
}
