#!/usr/bin/env bash
# Runs each cargo-fuzz target (fuzz/fuzz_targets) for N seconds; exits non-zero on a crash.
#
#   scripts/fuzz.sh [SECONDS]          # default 60 per target
#   FUZZ_TARGETS="cdr_decode" scripts/fuzz.sh 10
#
# Uses the nightly toolchain when installed, else RUSTC_BOOTSTRAP=1 on the default one
# (cargo-fuzz needs -Z sanitizer flags). Installs cargo-fuzz if it is missing. Seeds the corpus
# with small valid bags and messages from the skytrack-bag `fuzz_seeds` example.
set -euo pipefail

seconds="${1:-60}"
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

if cargo +nightly --version >/dev/null 2>&1; then
    cargo=(cargo +nightly)
else
    cargo=(cargo)
    export RUSTC_BOOTSTRAP=1
fi

if ! cargo fuzz --version >/dev/null 2>&1; then
    cargo install cargo-fuzz --locked
fi

corpus="$root/fuzz/corpus"
if [ ! -d "$corpus/bag_reader" ] || [ ! -d "$corpus/cdr_decode" ]; then
    cargo run --quiet -p skytrack-bag --example fuzz_seeds -- "$corpus"
fi

targets="${FUZZ_TARGETS:-bag_reader cdr_decode}"
for target in $targets; do
    echo "== fuzzing $target for ${seconds}s"
    # -rss_limit_mb bounds memory (the reader caps chunks at 8 MiB in the target);
    # -timeout flags inputs that take more than 10 s as hangs.
    "${cargo[@]}" fuzz run "$target" "$corpus/$target" -- \
        -max_total_time="$seconds" -rss_limit_mb=2048 -timeout=10 -print_final_stats=1
done
echo "== no crashes"
