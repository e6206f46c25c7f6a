"""Shared fixtures: the repository root, the paper's scenario, and the `amfc` binary to compare with."""

import os
import subprocess
from pathlib import Path

import pytest

import amfc

ROOT = Path(__file__).resolve().parents[3]
FIG4A = ROOT / "scenarios" / "fig4a.toml"


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def fig4a() -> "amfc.Scenario":
    return amfc.Scenario.from_toml(FIG4A)


def find_amfc_bin() -> Path:
    """The CLI binary: $AMFC_BIN (set by scripts/test.sh), else target/ci, target/release or target/debug."""
    env = os.environ.get("AMFC_BIN")
    if env:
        path = Path(env)
        if not path.is_file():
            pytest.fail(f"AMFC_BIN={env} does not exist; build it with cargo build -p amfc-cli --release")
        return path
    for profile in ("ci", "release", "debug"):
        path = ROOT / "target" / profile / "amfc"
        if path.is_file():
            return path
    pytest.fail(
        "no amfc binary: set AMFC_BIN or build it with `cargo build -p amfc-cli --release` "
        "(scripts/test.sh does both)"
    )


class Cli:
    """Runs the `amfc` binary from the repository root."""

    def __init__(self, binary: Path):
        self.binary = binary

    def run(self, *args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [str(self.binary), *args], cwd=ROOT, capture_output=True, text=True, timeout=300
        )

    @staticmethod
    def error(result: subprocess.CompletedProcess) -> str:
        """The message of the CLI's one `error: <message>` line on stderr."""
        lines = [line for line in result.stderr.splitlines() if line.startswith("error: ")]
        assert len(lines) == 1, f"expected one error line, got stderr:\n{result.stderr}"
        return lines[0][len("error: "):]


@pytest.fixture(scope="session")
def cli() -> Cli:
    return Cli(find_amfc_bin())
