//! `modlat info`.

/// Arguments of `modlat info`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `modlat info`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}
