#!/usr/bin/env bash
# The Python package's check: a fresh virtual environment (under target/), the package
# installed from python/ as a user would (`pip install ./python`), then its pytest suite.
# Run from anywhere; expects `cargo build --release` to have built target/release/fnt,
# which the suite compares the package's output with.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/py-venv
rm -rf "$venv"
python3 -m venv "$venv"
"$venv/bin/pip" install --quiet ./python pytest numpy
"$venv/bin/pytest" -q python/tests
