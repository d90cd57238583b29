"""Shared fixtures: the repository root, the command-line binary, the shipped files."""

import json
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LIBRARY = "signatures/liu2023/library.jsonl"
EXAMPLE = "signatures/liu2023/examples/half-sine_4.3mm.mcap"
HEALTHY = "signatures/liu2023/examples/healthy.mcap"


def data_dir():
    """The real recordings (CWRU, MFPT): $FEEDDIAG_DATA, else ../shared/data beside the repository."""
    d = Path(os.environ.get("FEEDDIAG_DATA", ROOT.parent / "shared" / "data"))
    return d if d.is_dir() else None


@pytest.fixture(scope="session", autouse=True)
def at_root():
    """Every test runs at the repository root, so that the CLI and the binding name files alike."""
    before = os.getcwd()
    os.chdir(ROOT)
    yield
    os.chdir(before)


@pytest.fixture(scope="session")
def cli():
    """Run the release binary (`cargo build --release` makes it; CI's `cargo test --release` does)."""
    exe = Path(os.environ.get("FEEDDIAG_BIN", ROOT / "target" / "release" / "feeddiag"))
    if not exe.exists():
        if os.environ.get("CI") == "true":
            pytest.fail(f"{exe} is missing: build it with cargo build --release")
        pytest.skip(f"{exe} is missing (cargo build --release)")

    def run(*args, stdin=None, json_lines=False):
        p = subprocess.run(
            [str(exe), *map(str, args)],
            cwd=ROOT,
            input=stdin,
            capture_output=True,
            check=False,
        )
        assert p.returncode == 0, p.stderr.decode()
        out = p.stdout.decode()
        if json_lines:
            return [json.loads(line) for line in out.splitlines() if line.strip()]
        return json.loads(out)

    return run


@pytest.fixture(scope="session")
def library(at_root):
    import feeddiag

    return feeddiag.SignatureLibrary.load(LIBRARY)
