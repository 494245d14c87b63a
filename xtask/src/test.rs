//! `cargo xtask test`: the whole test suite, Rust and Python. Runs
//! `cargo test --release --workspace --locked`, then installs the Python
//! package the README's way (`pip install ./python`) into a virtual
//! environment (`target/venv`, created with the test requirements when
//! missing) and runs pytest on `python/tests`. The pip build reuses the
//! workspace's compiled dependencies in `target/` (docs/architecture.md,
//! modlat-python).

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, bail};
use clap::Args;

use crate::common::workspace_root;

/// Options of `cargo xtask test`.
#[derive(Args, Clone, Debug)]
pub struct TestArgs {
    /// Skip the cargo tests (run only the Python side).
    #[arg(long)]
    pub python_only: bool,
    /// Skip the Python side (run only the cargo tests).
    #[arg(long)]
    pub rust_only: bool,
    /// Python interpreter the virtual environment is created from.
    #[arg(long, default_value = "python3")]
    pub python: String,
}

/// What the test virtual environment needs besides the package itself.
const REQUIREMENTS: &[&str] = &["pytest", "scipy", "dask[distributed]", "numpy"];

fn run(what: &str, command: &mut Command) -> anyhow::Result<()> {
    eprintln!("xtask test: {what}");
    let status = command.status().with_context(|| format!("starting {what}"))?;
    if !status.success() {
        bail!("{what} failed ({status})");
    }
    Ok(())
}

/// The virtual environment's interpreter, creating the environment (and
/// installing the test requirements) when it is missing.
fn venv(root: &Path, python: &str) -> anyhow::Result<PathBuf> {
    let dir = root.join("target").join("venv");
    let bin = dir.join("bin").join("python");
    if !bin.exists() {
        run("creating target/venv", Command::new(python).args(["-m", "venv"]).arg(&dir))?;
    }
    let ready = Command::new(&bin)
        .args(["-c", "import pytest, scipy, numpy, dask.distributed"])
        .status()
        .is_ok_and(|s| s.success());
    if !ready {
        run(
            "installing the test requirements",
            Command::new(&bin).args(["-m", "pip", "install", "--quiet"]).args(REQUIREMENTS),
        )?;
    }
    Ok(bin)
}

/// Runs `cargo xtask test`.
pub fn run_tests(args: &TestArgs) -> anyhow::Result<()> {
    let root = workspace_root();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    if !args.python_only {
        run(
            "cargo test --release --workspace --locked",
            Command::new(&cargo).current_dir(&root).args(["test", "--release", "--workspace", "--locked"]),
        )?;
    }
    if args.rust_only {
        return Ok(());
    }
    let python = venv(&root, &args.python)?;
    let start = std::time::Instant::now();
    run(
        "pip install ./python",
        Command::new(&python).current_dir(&root).args(["-m", "pip", "install", "--quiet", "./python"]),
    )?;
    eprintln!("xtask test: installed the package in {:.1} s", start.elapsed().as_secs_f64());
    // The CLI the Python results are compared with: the binary cargo test built.
    let cli = root.join("target").join("release").join("modlat");
    if !cli.exists() {
        run(
            "cargo build --release -p modlat-cli",
            Command::new(&cargo).current_dir(&root).args(["build", "--release", "-p", "modlat-cli", "--locked"]),
        )?;
    }
    // From the workspace root, so that `import modlat` finds the installed
    // package, not the source folder python/modlat.
    run(
        "pytest python/tests",
        Command::new(&python).current_dir(&root).env("MODLAT_CLI", &cli).args(["-m", "pytest", "-q", "python/tests"]),
    )
}
