//! `piezoctl simulate`.

use clap::Args;

/// Arguments of `piezoctl simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {}

/// Run `piezoctl simulate`.
pub fn run(_args: &SimulateArgs) -> anyhow::Result<()> {
    anyhow::bail!("simulate is being built")
}
