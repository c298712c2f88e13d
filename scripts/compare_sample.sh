#!/usr/bin/env bash
# The after-the-game workflow on synthetic data, end to end: renders a thesis scene (exact ground
# truth), replays it through skytrack (its /tf is the truth a robot is scored against), simulates
# the robot's own localization from the ground truth (scripts/simulate_robot_estimate.py: noise,
# latency, a flip window, in its own `map` frame offset from `field`, stating its noise as a
# PoseWithCovarianceStamped covariance), and scores it with
# `skytrack compare --align se2 --estimate-offset` (table on stdout, OUT_DIR/compare.json), each
# number found printed beside the one injected, and the sample report OUT_DIR/report/index.html
# (charts over the field and over time, tables); then once more with the latency given
# (`--t-offset`, OUT_DIR/compare_t_offset.json), to see what the offset search costs; and the
# robot's ball estimates against skytrack's /balls (OUT_DIR/report_balls/index.html).
#
# Usage: scripts/compare_sample.sh [OUT_DIR]     (default target/compare_sample)
#   FRAMES=N      (environment) frames to render (default 60: 3 s at 20 fps)
#   ROBOT=NAME    (environment) the robot simulated and scored (default robot_4)
#   SKYTRACK=BIN  (environment) a built skytrack binary to use instead of building
#                 `cargo build --release -p skytrack` (e.g. target/debug/skytrack)
# Needs the set-up of scripts/setup.sh (the venv .venv with rosbags).
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-target/compare_sample}"
frames="${FRAMES:-60}"
robot="${ROBOT:-robot_4}"
py=.venv/bin/python
[ -x "$py" ] || { echo "no venv at .venv: run scripts/setup.sh first" >&2; exit 1; }
if [ -n "${SKYTRACK:-}" ]; then
  bin="$SKYTRACK"
else
  cargo build --release --locked -q -p skytrack
  bin=target/release/skytrack
fi

# What the simulated robot gets wrong (compare should give these back).
latency=0.05        # s: the pose of time t stamped t + latency
noise_pos=0.01      # m, per axis x and y: APE trans_part rmse about sqrt(2) * 0.01 = 0.014 m
noise_yaw=1.0       # deg
map_offset=(0.4 -0.3 8)   # field -> map: x m, y m, yaw deg (found by --align se2)
flip=(1.0 1.2)      # s after the first stamp: the robot believes itself mirrored
ball_noise=0.02     # m, per axis: the robot's ball estimates (in base_footprint)
ball_miss=3         # balls the robot misses
ball_false=3        # false ball reports

mkdir -p "$out"
rm -rf "$out/thesis" "$out/thesis.mcap" "$out/${robot}_estimate" "$out"/compare* "$out/report" "$out/report_balls"
"$bin" synth --scene thesis --frames "$frames" --seed 1 --out "$out/thesis"
"$bin" replay --config "$out/thesis/config.yaml" --input "$out/thesis" --output "$out/thesis.mcap"
"$py" scripts/simulate_robot_estimate.py "$out/thesis" "$out/${robot}_estimate" --robot "$robot" \
  --rate 30 --seed 1 --latency "$latency" --noise-pos "$noise_pos" --noise-yaw-deg "$noise_yaw" \
  --map-offset "${map_offset[@]}" --flip "${flip[@]}" --covariance 1 \
  --balls "/$robot/balls" --ball-noise "$ball_noise" --ball-miss "$ball_miss" --ball-false "$ball_false" \
  | tee "$out/${robot}_estimate.json"
echo
echo "injected: latency $latency s (offset -$latency expected), noise $noise_pos m per axis, $noise_yaw deg," \
  "field -> map ${map_offset[*]}, flip window ${flip[*]} s"

truth="$out/thesis.mcap:/tf:field.$robot"
estimate="$out/${robot}_estimate:/$robot/pose"
summary() {  # injected beside found, so a wrong answer shows
  "$py" - "$1" "$out/${robot}_estimate.json" "$latency" "$noise_pos" "${map_offset[@]}" <<'EOF'
import json, math, sys
r, sim = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))
lat, noise, mx, my, myaw = map(float, sys.argv[3:8])
a = r['alignment']
yaw = math.degrees(math.atan2(a['rotation'][1][0], a['rotation'][0][0]))
print('                    found      injected')
print(f"time offset s   {r['time_offset_s']:+10.4f}    {-lat:+10.4f}")
print(f"field->map yaw  {yaw:+10.3f}    {myaw:+10.3f}  deg")
print(f"field->map x    {a['translation'][0]:+10.4f}    {mx:+10.4f}  m")
print(f"field->map y    {a['translation'][1]:+10.4f}    {my:+10.4f}  m")
print(f"flips           {r['flips']['count']:10d}    {sim['flipped']:10d}")
print(f"trans rmse m    {r['ape']['trans_part']['rmse']:10.4f}    {noise * math.sqrt(2):10.4f}  (sqrt(2) x noise)")
n = r.get('nees')
if n:
    print(f"NEES mean       {n['mean']:10.3f}    {n['dof']:10d}  (dof; consistent in [{n['mean_interval_95'][0]:.2f}, {n['mean_interval_95'][1]:.2f}]: {n['consistent']})")
EOF
}

echo
echo "== skytrack compare --align se2 --estimate-offset"
"$bin" compare --truth "$truth" --estimate "$estimate" --align se2 --estimate-offset \
  --json "$out/compare.json" --report "$out/report" --config "$out/thesis/config.yaml" \
  | tee "$out/compare.txt"
summary "$out/compare.json"

# The same with the latency given by hand: what is left is the alignment's and the noise's.
echo
echo "== skytrack compare --align se2 --t-offset -$latency (the latency given)"
"$bin" compare --truth "$truth" --estimate "$estimate" --align se2 --t-offset "-$latency" \
  --json "$out/compare_t_offset.json" | tee "$out/compare_t_offset.txt"
summary "$out/compare_t_offset.json"
# Balls: skytrack's /balls against the robot's ball estimates, resolved into field through the
# robot's own map -> base_footprint and the field -> map found above (here: the injected one).
echo
echo "== skytrack compare balls (/balls against /$robot/balls; injected $ball_miss misses, $ball_false false reports, $ball_noise m noise per axis)"
"$bin" compare --truth "$out/thesis.mcap:/balls" --estimate "$out/${robot}_estimate:/$robot/balls" \
  --fixed-tf "field.map=${map_offset[0]},${map_offset[1]},${map_offset[2]}" --robot-frame "$robot" \
  --json "$out/compare_balls.json" --report "$out/report_balls" --config "$out/thesis/config.yaml" \
  | tee "$out/compare_balls.txt"
echo "wrote $out/compare.json, $out/compare_t_offset.json, $out/compare_balls.json, their tables (.txt)" \
  "and the reports $out/report/index.html, $out/report_balls/index.html"
