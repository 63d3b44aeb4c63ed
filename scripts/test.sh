#!/usr/bin/env bash
# The test command: installs what the tests need, builds everything, runs every test suite —
# Rust (cargo test), C/C++ (CMake + ctest, valgrind, installed-package consumers), Python
# bindings and peer tests (pytest). Exit status is non-zero when anything fails.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON="${PYTHON:-python3}"
export PATH="$HOME/.cargo/bin:$PATH"

scripts/install-deps.sh

echo "== cargo build (release)"
cargo build --release --workspace --locked

echo "== clippy on the C ABI crate (every unsafe block carries its SAFETY argument)"
# teleskill-ffi's lib.rs denies unsafe_op_in_unsafe_fn and clippy::undocumented_unsafe_blocks (the
# lints are set there, not here, so the path dependencies are not held to them); other lints warn.
cargo clippy --release -p teleskill-ffi --locked --lib

echo "== cargo test"
cargo test --release --workspace --locked

echo "== Rust examples"
cargo run --release --locked -q -p teleskill --example 01_dynamics
cargo run --release --locked -q -p teleskill-control --example 02_impedance

echo "== API reference (rustdoc for the crates, Doxygen for the C header; warnings fail)"
# Units in brackets ("[m]", "[s]") are the docs' convention, not intra-doc links.
RUSTDOCFLAGS="-D warnings -A rustdoc::broken_intra_doc_links" cargo doc --release --no-deps --workspace --lib --locked
mkdir -p build && doxygen docs/Doxyfile

echo "== C / C++ (CMake package, ctest, consumers)"
scripts/test-cmake.sh

echo "== Python bindings"
"$PYTHON" -m pip install -q --disable-pip-version-check --root-user-action=ignore ./python

echo "== Python peer tests"
TELESKILL_BIN="$PWD/target/release/teleskill" "$PYTHON" -m pytest -q tests/python
