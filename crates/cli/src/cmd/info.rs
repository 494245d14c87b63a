//! `modlat info MESH [--json]`: the validation report of a mesh file.

use std::path::PathBuf;

use modlat_mesh::validate;

/// Exit status of `modlat info --strict` when the report lists a problem.
pub const STRICT_STATUS: i32 = 2;

/// An error that asks for a particular exit status (the message still goes to stderr).
#[derive(Debug)]
pub struct ExitStatus {
    /// The status.
    pub code: i32,
    /// The message.
    pub message: String,
}

impl std::fmt::Display for ExitStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for ExitStatus {}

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
        return Err(ExitStatus {
            code: STRICT_STATUS,
            message: format!("{}: {} problem(s) found", args.mesh.display(), report.problems.len()),
        }
        .into());
    }
    Ok(())
}
