#!/usr/bin/env bash
# Runs every gate and test of amfc: formatting, clippy with warnings denied, the docs and the
# benches' build; the Rust workspace (unit, integration, CLI end-to-end, doc tests); then the
# Python module built from this checkout in a fresh venv, ruff, stubtest and the pytest suites.
# Usage: scripts/test.sh        (from anywhere; needs only Rust and Python 3.9+)
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

echo "== gates: formatting, lints (warnings denied), documentation, benches compiled"
cargo fmt --all --check
cargo clippy --workspace --all-targets -- -D warnings
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --quiet
cargo bench --workspace --no-run --quiet

echo "== cargo test --workspace"
cargo test --workspace

echo "== amfc-control builds without std, and no dependency brings std in"
cargo build -p amfc-control --no-default-features
if cargo tree -p amfc-control --no-default-features -e features | grep -q 'feature "std"'; then
    echo 'amfc-control: a dependency turns on feature "std"' >&2
    exit 1
fi

echo "== building the amfc binary and the FMU library beside it for the end-to-end tests"
cargo build -p amfc-cli -p amfc-fmi --release
export AMFC_BIN="$root/target/release/amfc"

echo "== Python: venv, module from the checkout, test packages"
python3 -m venv .venv
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet ./crates/amfc-py
.venv/bin/python -m pip install --quiet pytest scipy pandas mcap mypy "dask[distributed]" fmpy==0.3.32 ruff control \
    matplotlib nbclient ipykernel nbformat

echo "== Python lint (ruff) and the stubs against the module (stubtest)"
.venv/bin/ruff check crates/amfc-py/python crates/amfc-py/tests tests benches
(cd target && "$root/.venv/bin/python" -m mypy.stubtest amfc._amfc)

echo "== pytest"
# --rootdir: without it pytest takes crates/amfc-py (its pyproject.toml) as the root and names the
# root tests/ files as if they were under it.
.venv/bin/python -m pytest --rootdir "$root" crates/amfc-py/tests tests
