//! `piezoctl hybas`.

use clap::Args;

/// Arguments of `piezoctl hybas`.
#[derive(Debug, Args)]
pub struct HybasArgs {}

/// Run `piezoctl hybas`.
pub fn run(_args: &HybasArgs) -> anyhow::Result<()> {
    anyhow::bail!("hybas is being built")
}
