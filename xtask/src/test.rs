//! `cargo xtask test`: the whole test suite, Rust and Python. Runs
//! `cargo test --release --workspace --locked`, then installs the Python
//! package the README's way (`pip install ./python`) into a virtual
//! environment (`target/venv`, created with the test requirements when
//! missing) and runs pytest on `python/tests`. The pip build reuses the
//! workspace's compiled dependencies in `target/` (docs/architecture.md,
//! modlat-python). Every data test that skips because its data is missing
//! logs itself (`MODLAT_SKIP_LOG`, `modlat_io::record_skip`); the count and
//! the list are printed at the end, so a skip is never silent.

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

/// The skipped data tests the run logged (`modlat_io::record_skip`, the
/// Python tests' `record_skip`), one `test<TAB>why` line each.
fn report_skips(log: &Path) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    if lines.is_empty() {
        eprintln!("xtask test: no data test skipped");
        return Ok(());
    }
    eprintln!(
        "xtask test: {} data test(s) skipped (MODLAT_REQUIRE_DATA=1 makes a missing data set an error):",
        lines.len()
    );
    for line in &lines {
        let (test, why) = line.split_once('\t').unwrap_or((line, ""));
        eprintln!("  {test}: {why}");
    }
    Ok(())
}

/// Runs `cargo xtask test`.
pub fn run_tests(args: &TestArgs) -> anyhow::Result<()> {
    let root = workspace_root();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    // Every skipped data test appends a line here; the count is printed at the end.
    let log = root.join("target").join("data-skips.log");
    std::fs::write(&log, "").with_context(|| format!("resetting {}", log.display()))?;
    let result = run_suites(args, &root, &cargo, &log);
    report_skips(&log)?;
    result
}

fn run_suites(args: &TestArgs, root: &Path, cargo: &str, log: &Path) -> anyhow::Result<()> {
    if !args.python_only {
        run(
            "cargo test --release --workspace --locked",
            Command::new(cargo).current_dir(root).env(modlat_io::SKIP_LOG_ENV, log).args([
                "test",
                "--release",
                "--workspace",
                "--locked",
            ]),
        )?;
    }
    if args.rust_only {
        return Ok(());
    }
    let python = venv(root, &args.python)?;
    let start = std::time::Instant::now();
    run(
        "pip install ./python",
        Command::new(&python).current_dir(root).args(["-m", "pip", "install", "--quiet", "./python"]),
    )?;
    eprintln!("xtask test: installed the package in {:.1} s", start.elapsed().as_secs_f64());
    // The CLI the Python results are compared with: the binary cargo test built.
    let cli = root.join("target").join("release").join("modlat");
    if !cli.exists() {
        run(
            "cargo build --release -p modlat-cli",
            Command::new(cargo).current_dir(root).args(["build", "--release", "-p", "modlat-cli", "--locked"]),
        )?;
    }
    // From the workspace root, so that `import modlat` finds the installed
    // package, not the source folder python/modlat.
    run(
        "pytest python/tests",
        Command::new(&python).current_dir(root).env("MODLAT_CLI", &cli).env(modlat_io::SKIP_LOG_ENV, log).args([
            "-m",
            "pytest",
            "-q",
            "python/tests",
        ]),
    )
}
