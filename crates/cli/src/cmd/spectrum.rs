//! `modlat spectrum`.

/// Arguments of `modlat spectrum`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `modlat spectrum`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}
