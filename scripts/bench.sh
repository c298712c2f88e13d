#!/usr/bin/env bash
# Reruns the benchmarks behind README.md's status table, on the report seeds (rendered after
# every threshold was chosen, docs/bench/seeds.md), and prints each README row with the
# reference measured beside it in the same run. Full outputs stay in OUT_DIR/*.log.
#
# usage: scripts/bench.sh [OUT_DIR]          (default target/bench-table)
#   BENCH_ONLY=bag,remap,tags,balls,pipeline,live,camera,compare   run only these rows (default all)
#   BENCH_BALL_FRAMES=N   shorten every ball scene to N frames (default: bench_balls' lengths)
#   BENCH_TAG_SEED=N      tag scenes' seed (default 101, the report set; 1 is the tuning set)
#   BENCH_BALL_SEEDS=fresh|tuning  (default fresh)
#   BENCH_ONLY=none       print the table from OUT_DIR's logs without running anything
#
# Takes about an hour on 2 cores when nothing is cached (rendering the scenes dominates; the
# bags land in bags/cache/ and the ball frames in OUT_DIR/balls, and are reused). The live row
# needs root for its network namespace (as the DDS tests do). Every bench prints its reference
# itself, so a row and its reference always come from the same run.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-target/bench-table}
mkdir -p "$out"
only=${BENCH_ONLY:-bag,remap,tags,balls,pipeline,live,camera,compare}
tag_seed=${BENCH_TAG_SEED:-101}
ball_seeds=${BENCH_BALL_SEEDS:-fresh}
want() { [[ ",$only," == *",$1,"* ]]; }

if [ "$only" != none ]; then
    scripts/setup.sh
    export SKYTRACK_PYTHON="$PWD/.venv/bin/python"
    echo "== building (release)"
    cargo build --release --locked -p skytrack --bin skytrack
    cargo build --release --locked -p skytrack-bag --example bench_read
    cargo build --release --locked -p skytrack-undistort --example bench_remap
    cargo build --release --locked -p skytrack-eval --example bench_tag_accuracy
    cargo build --release --locked -p skytrack-balls --example bench_balls --example ball_tiles
    cargo build --release --locked -p skytrack-pipeline --example bench_pipeline
    cargo build --release --locked -p skytrack-ros --example bench_live
fi
bin=target/release
suffix() { [ "$1" = 1 ] || echo "_s$1"; }

# a synthetic bag in bags/cache, rendered when missing: render NAME SCENE FRAMES SEED [EXTRA...]
render() {
    local name=$1 scene=$2 frames=$3 seed=$4
    shift 4
    if [ ! -f "bags/cache/$name/metadata.yaml" ]; then
        echo "== rendering bags/cache/$name"
        "$bin/skytrack" synth --scene "$scene" --frames "$frames" --seed "$seed" --out "bags/cache/$name" "$@"
    fi
}

run() { # run NAME CMD...: its output into OUT/NAME.log (and on the terminal)
    local name=$1
    shift
    echo "== $name: $*"
    "$@" 2>&1 | tee "$out/$name.log"
}

if want camera; then
    run camera cargo test --release --locked -p skytrack-camera --test opencv -- --nocapture
fi
if want bag; then
    run bag "$bin/examples/bench_read"
fi
if want remap; then
    run remap "$bin/examples/bench_remap" 20
fi
if want tags; then
    run tags "$bin/examples/bench_tag_accuracy" --seed "$tag_seed" \
        --out-dir "$out/tags" --plot "$out/tags/tilt_accuracy.png"
fi
if want balls; then
    if [ ! -f "$out/balls/heldout/labels.jsonl" ]; then
        run ball_tiles "$bin/examples/ball_tiles" "$out/balls/heldout" 600 1000 160
    fi
    run balls "$bin/examples/bench_balls" "$out/balls/heldout" "$out/balls" \
        ${BENCH_BALL_FRAMES:+"$BENCH_BALL_FRAMES"} --seeds "$ball_seeds"
fi
match="match_40$(suffix "$tag_seed")"
if want pipeline; then
    render "$match" match 40 "$tag_seed"
    run pipeline "$bin/examples/bench_pipeline" --input "bags/cache/$match" --passes 3
fi
if want live; then
    live_bag="bags/cache/${match}_jpeg90_420"
    if [ ! -f "$live_bag/metadata.yaml" ]; then
        render "${match}_jpeg90" match 40 "$tag_seed" --compressed jpeg:90
        .venv/bin/python tests/python/bag_jpeg_opencv.py "bags/cache/${match}_jpeg90" "$live_bag"
    fi
    run live "$bin/examples/bench_live" --skytrack "$bin/skytrack" --bag "$live_bag" \
        --rates 36 --repeat 10 --tracking
fi
if want compare; then
    run compare cargo test --release --locked -p skytrack-compare -- --nocapture
fi

# README's rows, each with the lines of its bench that hold ours and the reference (every row
# whose log is in OUT_DIR, so that a partial rerun prints beside the earlier rows)
section() { # section TITLE LOG GREP-PATTERN
    local log="$out/$2.log"
    echo
    echo "### $1"
    if [ ! -f "$log" ]; then
        echo "  (not run: $log missing)"
        return
    fi
    grep -E "$3" "$log" | sed 's/^/  /' || echo "  (no matching line in $log: the bench's output changed, read the log)"
}
echo
echo "================ README status table, rerun $(date -u +%F) on $(nproc) cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)) ================"
section "Bag read, payload MB/s (ours / the zstd crate alone, same run)" bag "^case|^skytrack-bag|^reference: zstd"
section "Camera model against OpenCV (largest difference, px)" camera "max|differ|test result"
section "AVX2 remap against cv2.remap (ours / OpenCV, same map and frames)" remap "ratio|max \|"
section "AprilTag accuracy, seed $tag_seed: ours | pupil_apriltags + cv2 | the same reference on our C library build" tags \
    "^## |3D error mean|orientation mean|recall of visible  |reports \(true/false\)|false reports|decoys"
section "Balls, $ball_seeds seeds: ours | HSV naive | HSV + our tracker" balls "^Seed set|AP@"
[ -f "$out/balls.log" ] && sed -n '/^All scenes/,/sustained on one core/p' "$out/balls.log" | sed 's/^/  /'
section "Pipeline frames/s on $match (best of 3 passes each; the Python reference full frame, tags only)" pipeline \
    "^pipeline|^runtime|^sequential|^python reference"
section "Live node over DDS at 36 Hz, JPEG 4:2:0, tag tracking (write -> /tf)" live \
    "^reference|rate Hz|^ +36"
section "Scoring against evo (cargo test -p skytrack-compare)" compare "evo|test result"
echo
echo "full outputs: $out/*.log"
