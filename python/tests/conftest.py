"""Shared helpers of the Python tests: the repository's fixtures and the
`modlat` command-line tool the results are compared with."""

import os
import pathlib
import shutil
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
FIXTURES = REPO / "fixtures"
WOLF0 = FIXTURES / "wolf0.off"
WOLF1 = FIXTURES / "wolf1.off"


def data_required():
    """MODLAT_REQUIRE_DATA set to anything but empty or 0 (the Rust side's reading)."""
    return os.environ.get("MODLAT_REQUIRE_DATA", "") not in ("", "0")


def record_skip(why):
    """Appends the skip to $MODLAT_SKIP_LOG (which `cargo xtask test` counts), then skips."""
    log = os.environ.get("MODLAT_SKIP_LOG")
    if log:
        test = os.environ.get("PYTEST_CURRENT_TEST", "?").split(" ")[0]
        with open(log, "a", encoding="utf-8") as f:
            f.write(f"{test}\t{why}\n")
    pytest.skip(why)


def cli_path():
    """The CLI binary: $MODLAT_CLI, else the workspace's release build."""
    env = os.environ.get("MODLAT_CLI")
    if env:
        return env
    built = REPO / "target" / "release" / "modlat"
    if built.exists():
        return str(built)
    return shutil.which("modlat")


@pytest.fixture(scope="session")
def cli():
    """Runs `modlat ARGS...` and returns its stdout. Missing binary: skip,
    or fail when MODLAT_REQUIRE_DATA is set (as CI does, after building it)."""
    path = cli_path()
    if path is None:
        message = "no modlat CLI binary (cargo build --release -p modlat-cli, or set MODLAT_CLI)"
        if data_required():
            pytest.fail(message)
        record_skip(message)

    def run(*args):
        done = subprocess.run([path, *map(str, args)], capture_output=True, text=True)
        assert done.returncode == 0, f"modlat {' '.join(map(str, args))} failed:\n{done.stderr}"
        return done.stdout

    return run


@pytest.fixture(scope="session")
def wolves():
    """(V0, F0, V1, F1) of the two fixture wolves."""
    import modlat

    v0, f0 = modlat.read_mesh(WOLF0)
    v1, f1 = modlat.read_mesh(WOLF1)
    return v0, f0, v1, f1
