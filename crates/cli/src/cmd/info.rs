//! `modlat info MESH [--json]`: the validation report of a mesh file.

use std::path::PathBuf;

use anyhow::bail;
use modlat_mesh::validate;

/// Arguments of `modlat info`.
#[derive(clap::Args)]
pub struct Args {
    /// Mesh file (.off, .obj, .ply).
    mesh: PathBuf,
    /// Print the report as JSON on stdout.
    #[arg(long)]
    json: bool,
    /// Exit with status 2 when the report lists any problem.
    #[arg(long)]
    strict: bool,
}

/// Runs `modlat info`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let raw = modlat_io::read_raw(&args.mesh)?;
    let report = validate(&raw.positions, &raw.faces);
    if args.json {
        let value = serde_json::json!({ "mesh": args.mesh, "report": report });
        println!("{}", serde_json::to_string_pretty(&value)?);
    } else {
        println!("{}", args.mesh.display());
        println!("{report}");
    }
    if args.strict && !report.is_clean() {
        bail!("{}: {} problem(s) found", args.mesh.display(), report.problems.len());
    }
    Ok(())
}
