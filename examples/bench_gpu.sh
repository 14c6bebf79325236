#!/usr/bin/env bash
# Training samples/s of every neural model on a GPU against this machine's CPU,
# in one run (docs/gpu.md). Usage, from the repository root:
#
#   bash examples/bench_gpu.sh wgpu     # any GPU wgpu finds (Vulkan, Metal, DX12)
#   bash examples/bench_gpu.sh cuda     # an NVIDIA GPU (needs the CUDA driver at run time)
#
# Environment: BATCH (32), STEPS (20), SCENARIOS (1000), MODELS ("hivt lanegcn wimp lstm-ed").
set -euo pipefail
feature="${1:-wgpu}"
case "$feature" in
  wgpu|cuda) ;;
  *) echo "usage: bash examples/bench_gpu.sh wgpu|cuda" >&2; exit 2 ;;
esac
batch="${BATCH:-32}"; steps="${STEPS:-20}"; scenarios="${SCENARIOS:-1000}"
models="${MODELS:-hivt lanegcn wimp lstm-ed}"
cargo build --release -p frenetshift --features "$feature"
bin="${CARGO_TARGET_DIR:-target}/release/frenetshift"
echo "device: $feature; batch $batch, $steps timed steps, $scenarios synthetic scenes, Frenet+ frame"
printf '%-10s %14s %14s %8s\n' model "cpu samples/s" "gpu samples/s" ratio
# samples/s of model $1 on device $2
rate() {
  "$bin" bench train --model "$1" --frame frenet --scenarios "$scenarios" \
    --batch "$batch" --steps "$steps" --device "$2" --json |
    python3 -c 'import json,sys; print(json.load(sys.stdin)["timing"]["samples_per_s"])'
}
for model in $models; do
  cpu=$(rate "$model" cpu)
  gpu=$(rate "$model" "$feature")
  python3 -c "print(f'{\"$model\":<10} {$cpu:>14,.1f} {$gpu:>14,.1f} {$gpu / $cpu:>7.2f}x')"
done
