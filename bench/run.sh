#!/usr/bin/env bash
# Every benchmark, one command: prints the Markdown tables that BENCHMARKS.md records.
#   usage: bench/run.sh [--quick]
# Run it on a quiet machine: the figures are wall times.
set -euo pipefail
cd "$(dirname "$0")/.."
quick=${1:-}
venv=.venv
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install -q --disable-pip-version-check -r tests/requirements.txt

echo "## machine"
echo
echo "$(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//'), $(date -u +%Y-%m-%d)"
echo
echo "## simulation: one 120 s unbounded-field evaluation (cargo bench --bench simulation)"
echo
if [ "$quick" = --quick ]; then export BENCH_REPEATS=3; fi
cargo bench -q --bench simulation
echo
echo "## the square roots' floor: what 24 exact square roots per antibody-step cost here (cargo bench --bench floor)"
echo
cargo bench -q --bench floor
echo
echo "## side by side with the Python peer (bench/side_by_side.py)"
echo
"$venv/bin/python" bench/side_by_side.py ${quick:+--quick}
echo
echo "## optimiser quality (cargo bench --bench quality)"
if [ "$quick" = --quick ]; then export QUALITY_SEEDS=1 QUALITY_GENERATIONS=10 QUALITY_GRID=7; fi
cargo bench -q --bench quality
echo
echo "## full paper configuration: N 30, G 200, 120 s horizon, dt 1 ms, one shape"
echo
cargo build -q --release
start=$(date +%s%N)
target/release/speed-advisor optimize --objective paper --shape trapezoid --seed 1 \
  --params-file params/paper-bounds.yaml ${quick:+--generations 10} --json > /tmp/paper-config.json
end=$(date +%s%N)
python3 - "$start" "$end" <<'PY'
import json, sys
d = json.load(open('/tmp/paper-config.json'))
wall = (int(sys.argv[2]) - int(sys.argv[1])) / 1e9
print(f"trapezoid: {d['generations']} generations, {d['evaluations']} evaluations, optimiser {d['elapsed_s']:.1f} s, "
      f"process wall {wall:.1f} s, best F {d['objective']:.4f} at {d['speed_mps'] * 3.6:.2f} km/h")
PY
echo
echo "## ROS 2 node latency: SpeedBump published -> first SpeedAdvisory received (bench/dds_latency.py)"
echo
"$venv/bin/python" bench/dds_latency.py ${quick:+--bumps 5}
