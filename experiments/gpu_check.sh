#!/usr/bin/env bash
# GPU check (issues 13 and 23): the same code on cuda_ad_rgb, for a session that is lent a device.
# Untested so far: no GPU has been lent. Runs in ~6-9 minutes on one H100; every result goes to
# $OUT (default renders/gpu_check) as JSON/PNG, and the CPU rows are re-measured on the same
# machine with VLCSIM_VARIANT=llvm_ad_rgb so the two columns compare like with like.
#   bash experiments/gpu_check.sh            # OUT=... PY=... to override
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
OUT=${OUT:-renders/gpu_check}
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > "$OUT/gpu.csv" || true

for variant in cuda_ad_rgb llvm_ad_rgb; do
  export VLCSIM_VARIANT=$variant
  $PY -c "from vlcsim.variant import mitsuba; print('variant', mitsuba().variant())" | tee "$OUT/$variant.txt"
  # 1. render the bars (iPhone 6, full resolution, 64 spp) and time it (second run: warm kernels)
  for run in cold warm; do
    echo "$variant render $run" >> "$OUT/$variant.txt"
    { time $PY -m vlcsim.cli render wall --camera iphone6 --spp 64 \
        --out "$OUT/bars_${variant}.png" ; } 2>> "$OUT/$variant.txt"
  done
  # 2. the sweep bench at the iPhone 6's full resolution (and the 640x480 headline row)
  timeout 300 $PY experiments/bench_sweep.py --camera iphone6 --native --spp 64 --json \
    > "$OUT/bench_iphone6_${variant}.txt" || echo "bench iphone6 $variant failed" >> "$OUT/$variant.txt"
  timeout 240 $PY experiments/bench_sweep.py --spp 64 --sensor-engine both --json \
    > "$OUT/bench_640_${variant}.txt" || echo "bench 640 $variant failed" >> "$OUT/$variant.txt"
  # 3. the sensor: the fused Dr.Jit kernel (on this variant's backend) against the numpy sensor
  timeout 240 $PY experiments/bench_sensor.py --repeats 3 --json \
    > "$OUT/bench_sensor_${variant}.txt" || echo "bench sensor $variant failed" >> "$OUT/$variant.txt"
  # 4. the quick benchmark population (images/s with the one-pass basis and the kernel sensor)
  timeout 300 $PY experiments/benchmark.py --quick --json \
    > "$OUT/population_${variant}.txt" || echo "population $variant failed" >> "$OUT/$variant.txt"
  # 5. a 10^4-point sweep (32x24, point-bound): files, points/s, peak RSS
  rm -rf "$OUT/sweep1e4_${variant}.zarr"
  timeout 300 $PY experiments/bench_scale.py --child sweep --points 10000 \
    --out "$OUT/sweep1e4_${variant}.zarr" > "$OUT/sweep1e4_${variant}.json" \
    || echo "sweep 1e4 $variant failed" >> "$OUT/$variant.txt"
  rm -rf "$OUT/sweep1e4_${variant}.zarr"
done
tail -n 3 "$OUT"/*.txt "$OUT"/*.json
