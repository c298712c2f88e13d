#!/usr/bin/env bash
# The whole test suite, from a fresh clone: set-up, formatting, lints, fuzzing, unit, integration
# and interop tests.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
export SKYTRACK_PYTHON="$PWD/.venv/bin/python"
echo "== cargo fmt"; cargo fmt --all -- --check
echo "== cargo clippy"; cargo clippy --workspace --all-targets --locked -- -D warnings
if [ -x scripts/fuzz.sh ]; then echo "== fuzz"; scripts/fuzz.sh "${SKYTRACK_FUZZ_SECONDS:-60}"; fi
echo "== cargo test"; cargo test --workspace --locked --no-fail-fast
