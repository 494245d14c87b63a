//! `modlat demo`.

/// Arguments of `modlat demo`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `modlat demo`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}
