#!/usr/bin/env bash
# The test command: installs what the tests need, builds everything, runs every test suite
# (Rust, Python peers, C/C++ when present). Exit status is non-zero when anything fails.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON="${PYTHON:-python3}"

scripts/install-deps.sh

echo "== cargo build (release)"
cargo build --release --workspace --locked 2>&1 | tail -n 3

echo "== cargo test"
cargo test --release --workspace --locked

echo "== python peer tests"
TELESKILL_BIN="$PWD/target/release/teleskill" "$PYTHON" -m pytest -q tests/python
