//! `piezoctl`: from raw piezo actuator recordings to a validated model and a tuned,
//! verified feedback controller.
//!
//! The binary is thin: `main` parses the command line and hands over to `run`, which
//! dispatches to one module per subcommand under `cmd/`. An error that reaches `main` is
//! printed with its chain of causes; the exit code says which kind it is ([`outcome`]):
//! 2 for unusable input (a file, a flag, a value), 3 for work that ran but whose result
//! failed ([`outcome::Failed`]: an unstable loop, a diverged run). Nothing is ever
//! half-written: outputs go through [`piezo_io::atomic`], inside one
//! [`piezo_io::atomic::Batch`] per run, so that a command's outputs are renamed into
//! place together when it has finished (with exit 0 or 3), and none of them when it
//! fails; SIGINT and SIGTERM remove the temporaries ([`signals`]).

mod args;
mod cmd;
mod examples;
mod outcome;

mod plot;
mod render;
mod signals;
mod units;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// piezoctl: model, identify, tune and simulate piezoelectric actuators.
#[derive(Debug, Parser)]
#[command(name = "piezoctl", version, about, long_about = None, propagate_version = true)]
#[command(after_help = examples::EXIT_STATUS)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Read damaged MCAP recordings (a CRC, the summary or the statistics do not check
    /// out) by a linear scan up to the damage, with a warning naming what failed and
    /// what was lost, instead of refusing them (identify, compare, noise, and simulate
    /// on a recorded input).
    #[arg(long, global = true)]
    recover: bool,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Simulate the sampled-data closed loop (or the open loop) of a plant and controller.
    Simulate(cmd::simulate::SimulateArgs),
    /// HYBAS hybrid actuator materials trade study (thesis Appendix A).
    Hybas(cmd::hybas::HybasArgs),
    /// Margins, root-locus crossings, closed loop and step of a plant and controller.
    Analyze(cmd::analyze::AnalyzeArgs),
    /// Tune a PID-family controller: Ziegler-Nichols, ISE-optimal, Ms/Mt-robust or manual.
    Tune(cmd::tune::TuneArgs),
    /// Identify a model from a recorded experiment: FRF, ARX procedure, ARMAX/OE/BJ, tf fit.
    Identify(cmd::identify::IdentifyArgs),
    /// Write an excitation signal (chirp, PRBS, multisine, sine, step, doublet) to CSV or MCAP.
    Excite(cmd::excite::ExciteArgs),
    /// Compare an identified model with a record: fit %, k-step prediction, residual tests.
    Compare(cmd::compare::CompareArgs),
    /// Identify hysteresis and creep in front of a plant's linear dynamics from a record.
    Hysteresis(cmd::hysteresis::HysteresisArgs),
    /// The voltage that drives a desired position through a hysteresis model's inverse.
    Compensate(cmd::compensate::CompensateArgs),
    /// Noise analysis of sine-driven records (thesis 2.7): SNAR and smallest displacement.
    Noise(cmd::noise::NoiseArgs),
    /// Periodic scans: feedback alone, model-inverse feedforward (ZPETC) and iterative
    /// learning control with its convergence check, on the sampled loop.
    Scan(cmd::scan::ScanArgs),
    /// Noise budget of the sampled loop: each source through its path, nm RMS, 6-sigma resolution.
    Budget(cmd::budget::BudgetArgs),
    /// A controller's law at the loop rate as a C header (double and Q2.29 sections) or a
    /// controller file with its [discrete] sections.
    Export(cmd::export::ExportArgs),
    /// The whole thesis workflow on the embedded defaults, every thesis figure (with its
    /// independent reproduction, docs/golden.md) beside piezoctl's own: chirp experiment,
    /// identification, ZN tuning, step test.
    Reproduce(cmd::reproduce::ReproduceArgs),
    /// Print the shell completion script (bash, zsh, fish, elvish, powershell) on stdout.
    Completions(cmd::shell::CompletionsArgs),
    /// Print the man page (or write one per command into --dir).
    Man(cmd::shell::ManArgs),
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Simulate(args) => cmd::simulate::run(&args),
        Command::Hybas(args) => cmd::hybas::run(&args),
        Command::Analyze(args) => cmd::analyze::run(&args),
        Command::Tune(args) => cmd::tune::run(&args),
        Command::Identify(args) => cmd::identify::run(&args),
        Command::Excite(args) => cmd::excite::run(&args),
        Command::Compare(args) => cmd::compare::run(&args),
        Command::Noise(args) => cmd::noise::run(&args),
        Command::Hysteresis(args) => cmd::hysteresis::run(&args),
        Command::Compensate(args) => cmd::compensate::run(&args),
        Command::Budget(args) => cmd::budget::run(&args),
        Command::Scan(args) => cmd::scan::run(&args),
        Command::Export(args) => cmd::export::run(&args),
        Command::Reproduce(args) => cmd::reproduce::run(&args),
        Command::Completions(args) => cmd::shell::completions(&args),
        Command::Man(args) => cmd::shell::man(&args),
    }
}

/// Die quietly on a closed pipe (`piezoctl ... | head`), as command-line tools do,
/// instead of panicking in `println!`.
fn default_sigpipe() {
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE at start-up, before any
    // other thread exists, has no other effect on the program.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn main() -> ExitCode {
    default_sigpipe();
    let cli = Cli::parse();
    piezo_io::mcap_in::set_recover(cli.recover);
    signals::install();
    let batch = piezo_io::atomic::Batch::begin();
    let result = match run(cli) {
        Ok(()) => batch.commit().map_err(anyhow::Error::from),
        // A result that ran but failed keeps its outputs and report (exit 3).
        Err(e) if outcome::exit_code(&e) == outcome::EXIT_FAILED => {
            batch.commit().map_err(anyhow::Error::from).and(Err(e))
        }
        Err(e) => Err(e),
    };
    for w in piezo_io::mcap_in::take_warnings() {
        eprintln!("warning: {w}");
    }
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err}");
            for cause in err.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::from(outcome::exit_code(&err))
        }
    }
}
