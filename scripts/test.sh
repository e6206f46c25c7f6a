#!/usr/bin/env bash
# Runs every gate and test of amfc: formatting, clippy with warnings denied (every target: the
# benches' and examples' code too), the docs; the Rust workspace (unit, integration, CLI end to
# end, doc tests); then the Python module built from this checkout in a fresh venv, ruff, stubtest
# and the pytest suites.
#
# Everything that runs is built once, in the optimised `ci` profile (release code with overflow
# checks, Cargo.toml): the Rust tests, the `amfc` binary and the FMU library the Python tests call,
# and the wheel, all in target/ci. docs/testing.md has what each step costs.
# Usage: scripts/test.sh        (from anywhere; needs only Rust and Python 3.9+)
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
profile=ci

step() { printf '== %s (%s)\n' "$1" "$(date -u +%H:%M:%S)"; }

step "gates: formatting, lints on every target (warnings denied), documentation"
cargo fmt --all --check
cargo clippy --workspace --all-targets -- -D warnings
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --quiet

step "cargo test --workspace (profile $profile), with the amfc binary and the FMU library"
# The CLI and FMU builds first: the tests' build then reuses every crate of them.
cargo build --profile "$profile" -p amfc-cli -p amfc-fmi
cargo test --profile "$profile" --workspace
export AMFC_BIN="$root/target/$profile/amfc"

step "amfc-control builds without std, and no dependency brings std in"
# This toolchain has only the host target (no rust-src, no thumbv7em): a no_std build for a
# microcontroller cannot run here, so the check is the host build without the std feature.
cargo build -p amfc-control --no-default-features
if cargo tree -p amfc-control --no-default-features -e features | grep -q 'feature "std"'; then
    echo 'amfc-control: a dependency turns on feature "std"' >&2
    exit 1
fi

step "Python: venv, module from the checkout (profile $profile, target/), test packages"
python3 -m venv .venv
.venv/bin/python -m pip install --quiet --upgrade pip
# maturin builds in this workspace's target/ with the same profile, so amfc-core is not compiled
# again for the wheel.
MATURIN_PEP517_ARGS="--profile $profile" .venv/bin/python -m pip install --quiet ./crates/amfc-py
.venv/bin/python -m pip install --quiet pytest scipy pandas mcap mypy "dask[distributed]" fmpy==0.3.32 ruff control \
    matplotlib nbclient ipykernel nbformat "tomli; python_version < '3.11'"

step "Python lint (ruff) and the stubs against the module (stubtest)"
.venv/bin/ruff check crates/amfc-py/python crates/amfc-py/tests tests benches
(cd target && "$root/.venv/bin/python" -m mypy.stubtest amfc._amfc)

step "pytest"
# --rootdir: without it pytest takes crates/amfc-py (its pyproject.toml) as the root and names the
# root tests/ files as if they were under it.
.venv/bin/python -m pytest --rootdir "$root" crates/amfc-py/tests tests
step "done"
