//! Examples for every command's `--help` (clap `after_help`), as ripgrep and hyperfine
//! show them: real invocations, in the order of a workflow (each one runs after the ones
//! before it, from a directory that holds `data/`; tests/e2e/help.rs runs them all and
//! checks that the README gives the same ones).

/// A command's examples with the exit status after them.
macro_rules! examples {
    ($text:literal) => {
        concat!(
            $text,
            "\n\nExit status: 0 success, 2 bad input or usage, 3 the work ran but its result \
             failed (piezoctl --help)"
        )
    };
}

/// Exit status, shown in the top-level `--help` (values from [`crate::outcome`]).
pub const EXIT_STATUS: &str = "\
Exit status:
  0  success
  2  bad input or usage: a file, a flag or a value is unusable (nothing is written)
  3  the work ran but its result failed: an unstable or diverging loop, a fit that did not
     converge when convergence was asked for (the outputs are written, the report says why)";

pub const EXCITE: &str = examples!(
    "\
Examples:
  The thesis's chirp (100 Hz - 10 kHz, 6 V, 2^19 samples at 50 kHz) as MCAP:
    piezoctl excite --signal chirp -o chirp.mcap
  A 210 Hz sine for the noise analysis, 2^17 samples:
    piezoctl excite --signal sine --samples 131072 -o sine.mcap
  A PRBS of a 12-bit register, each value held 4 samples, as CSV:
    piezoctl excite --signal prbs --bits 12 --hold 4 -o prbs.csv
  A 5 Hz triangle in five amplitude steps down from -50..500 V, 2 s (for hysteresis):
    piezoctl excite --signal triangle --freq 5Hz --samples 100000 -o tri.csv
  The chirp in blocks of 1000 samples (a quarter of the size; Foxglove plots the default
  per-sample layout), stamped from a real start time:
    piezoctl excite -o chirp_blocks.mcap --mcap-layout block --start-time 2026-12-16T17:00:00Z"
);

pub const SIMULATE: &str = examples!(
    "\
Examples:
  The thesis loop's 1 um step under its ZN-PI, metrics as text:
    piezoctl simulate --step 1um
  The staircase of thesis Fig 5.14, drawn:
    piezoctl simulate --staircase 0.25um --plot staircase.png
  A recorded voltage through the identified BJ actuator with its noise, as a record:
    piezoctl simulate --input chirp.mcap --plant data/plant/actuator_bj.toml --noise -o rec.mcap
  That triangle through the synthetic hysteretic actuator with its noise, as a record:
    piezoctl simulate --plant thesis-hysteresis --input tri.csv --noise -o hr.csv
  A 10 Hz scan of 0..20 um (its reference_um column is compensate's --reference):
    piezoctl simulate --triangle 20um --period 100ms --duration 300ms -o scan.csv
  The scan under the ZN-PI on the hysteretic actuator, without and with its inverse:
    piezoctl simulate --plant thesis-hysteresis --triangle 20um --compensate-hysteresis --plot c.png"
);

pub const IDENTIFY: &str = examples!(
    "\
Examples:
  The thesis's procedure on the shipped records (FRF, ARX scan, ARMAX/OE/BJ by fit %):
    piezoctl identify data/records/ident.mcap --validate data/records/valid.mcap
  A continuous transfer function fit, written as a plant file, with its Bode plot:
    piezoctl identify rec.mcap --structure tf -o model.toml --plot bode.png"
);

pub const COMPARE: &str = examples!(
    "\
Examples:
  Fit %, k-step predictions and residual tests of the BJ model on the validation record:
    piezoctl compare data/plant/actuator_bj.toml data/records/valid.mcap
  The same as JSON:
    piezoctl compare data/plant/actuator_bj.toml data/records/valid.mcap --json
  Drawn as MATLAB's compare and resid, the simulated output written as CSV:
    piezoctl compare data/plant/actuator_bj.toml data/records/valid.mcap --plot c.png -o c.csv"
);

pub const TUNE: &str = examples!(
    "\
Examples:
  Closed-loop Ziegler-Nichols as the thesis printed it, written and drawn:
    piezoctl tune --method zn --thesis-variant -o zn.toml --plot zn.png
  ISE-optimal PI on the embedded thesis plant, as JSON:
    piezoctl tune --method ise --json
  Manual gains, the loop report only:
    piezoctl tune --method manual --kp 0.864 --ki 2894
  The PI of least predicted position noise at 30 Hz, with the trade-off curve drawn:
    piezoctl tune --objective noise --min-bandwidth 30Hz --plot tradeoff.png
  The notch-PI of least predicted noise at 300 Hz under its design's bounds, written:
    piezoctl tune --objective noise --method notch-pi --min-bandwidth 300Hz -o quiet.toml
  A notch and a PI designed on the sampled loop (beside ZN-PI, ISE-PI and Ms), written:
    piezoctl tune --method notch-pi -o notch.toml
  Integral resonant control with an outer integral, judged with the 16-bit converters:
    piezoctl tune --method irc-pi --quantization"
);

pub const ANALYZE: &str = examples!(
    "\
Examples:
  Margins, poles and step of the thesis plant under the controller tuned above, drawn:
    piezoctl analyze --controller zn.toml --plot loop.png
  The identified model under the embedded ZN-PI, as JSON:
    piezoctl analyze model.toml --controller zn-pi --json"
);

pub const NOISE: &str = examples!(
    "\
Examples:
  SNAR and smallest displacement of a sine-driven record (thesis 2.7):
    piezoctl simulate --input sine.mcap --plant data/plant/actuator_bj.toml --noise -o sine_rec.mcap
    piezoctl noise sine_rec.mcap
  Around another reference frequency, a wider band:
    piezoctl noise sine_rec.mcap --freq 210Hz --band 5Hz
  The noise model as spectra (white level, 1/f corner), written as a plant file's [noise]:
    piezoctl noise sine_rec.mcap --resolution 1Hz --floor-band none -o noisy.toml"
);

pub const EXPORT: &str = examples!(
    "\
Examples:
  The ZN-PI's law at 50 kHz as a C header (double and Q2.29 sections):
    piezoctl export zn-pi -o zn_pi.h
  A controller file rewritten with its [discrete] sections at 50 kHz:
    piezoctl export zn-pi -o zn_pi_50k.toml"
);

pub const BUDGET: &str = examples!(
    "\
Examples:
  Position noise of the thesis rig under its ZN-PI, source by source:
    piezoctl budget
  The same under the tuned controller file, as JSON, with the cumulative RMS drawn:
    piezoctl budget --controller zn.toml --json --plot budget.png"
);

pub const HYBAS: &str = examples!(
    "\
Examples:
  The deflection profile with the EAP active at 200 V_RMS, drawn:
    piezoctl hybas --active eap --voltage 200Vrms --plot beam.png
  The whole trade study (thesis Figs A.3-A.7) as figures and CSV:
    piezoctl hybas --trade-study --plot study.svg -o study.csv"
);

pub const REPRODUCE: &str = examples!(
    "\
Examples:
  The thesis workflow end to end, every figure beside its reproduction:
    piezoctl reproduce
  With another noise seed, as JSON:
    piezoctl reproduce --seed 7 --json"
);

pub const COMPLETIONS: &str = examples!(
    "\
Examples:
  Bash (for the current user):
    piezoctl completions bash > ~/.local/share/bash-completion/completions/piezoctl
  Zsh (a directory on $fpath):
    piezoctl completions zsh > ~/.zfunc/_piezoctl
  Fish:
    piezoctl completions fish > ~/.config/fish/completions/piezoctl.fish"
);

pub const MAN: &str = examples!(
    "\
Examples:
  The page of piezoctl into a file (read it with `man ./piezoctl.1`):
    piezoctl man > piezoctl.1
  One page per command (piezoctl.1, piezoctl-tune.1, ...) into a man directory:
    piezoctl man --dir ~/.local/share/man/man1"
);

pub const HYSTERESIS: &str = examples!(
    "\
Examples:
  Hysteresis and creep of that record through the thesis dynamics, drawn, as a plant file:
    piezoctl hysteresis hr.csv --plant thesis --creep 50ms,500ms --plot loop.png -o hp.toml
  With an output polynomial for asymmetric loops, as JSON:
    piezoctl hysteresis hr.csv --plant thesis --poly-degree 3 --json"
);

pub const COMPENSATE: &str = examples!(
    "\
Examples:
  The voltage that scans scan.csv's reference through the identified inverse:
    piezoctl compensate --reference scan.csv --plant hp.toml -o voltage.csv
  The same through the synthetic actuator's own model, as JSON:
    piezoctl compensate --reference scan.csv --plant thesis-hysteresis -o v_true.csv --json"
);

pub const SCAN: &str = examples!(
    "\
Examples:
  A 1 um triangle at 100 Hz on the thesis rig (converters, noise), ZN-PI and 10 ILC iterations:
    piezoctl scan --triangle 1um --freq 100Hz --ilc 10 --quantization --noise
  The model-inverse feedforward alone, its feedforward written for simulate to replay:
    piezoctl scan --triangle 1um --freq 100Hz --inverse --feedforward-out ff.csv
  Learning with the plant gain 20 % low, traces per iteration and the error drawn:
    piezoctl scan --triangle 1um --ilc 10 --plant-gain-error=-20% -o scan.mcap --plot scan.png --json
  Repetitive control (a delay line of one period in the loop), its stability check first:
    piezoctl scan --triangle 1um --freq 100Hz --repetitive --quantization --noise"
);
