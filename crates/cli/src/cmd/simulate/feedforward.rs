//! `simulate --feedforward FILE`: a feedforward voltage from `scan --feedforward-out`,
//! added to the command before the limits; the file's own reference when no other is
//! given.

use super::*;
use piezo_io::feedforward_file::{Feedforward, read_feedforward};

/// The feedforward file of `--feedforward`, checked against `--rate`; `reference` and
/// `label` become the file's reference when no reference flag is given.
pub(super) fn of(
    args: &SimulateArgs,
    reference: &mut Reference,
    label: &mut String,
    inputs: &mut Vec<PathBuf>,
) -> Result<Option<Feedforward>> {
    Ok(match &args.feedforward {
        Some(p) => {
            inputs.push(p.clone());
            let ff = read_feedforward(p)?;
            if (ff.rate_hz - args.rate).abs() > 1e-9 * args.rate {
                bail!(
                    "--feedforward {}: computed at {} Hz, the loop runs at --rate {} Hz",
                    p.display(),
                    ff.rate_hz,
                    args.rate
                );
            }
            let own = [
                args.step,
                args.staircase,
                args.triangle,
                args.sine,
                args.doublet,
            ];
            if let (true, None, Some(r)) = (
                own.iter().all(Option::is_none),
                &args.reference_file,
                &ff.reference_um,
            ) {
                *reference = Reference::Periodic {
                    values_um: r.clone(),
                };
                *label = format!("reference of {} (periodic: {})", p.display(), ff.periodic);
            }
            Some(ff)
        }
        None => None,
    })
}
