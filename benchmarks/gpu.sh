#!/usr/bin/env bash
# The GPU checks, as one prepared script for a lent CUDA machine (about 10 minutes in all).
#
#   bash benchmarks/gpu.sh            # from the repository root, after `bash scripts/bootstrap.sh`
#
# 1. µs/step of hexagonal patches of 10⁴, 10⁵, 10⁶ cells, f64 then f32 (benchmarks/gpu.py);
# 2. 32 and 256 packed hexagonal scenes against one lone run;
# 3. the test suite on the GPU without the slow tests (pytest --arch gpu).
# Results: benchmarks/results/gpu_f64.json, gpu_f32.json, gpu_packed.json and gpu_tests.log.
# Each step has its own time limit, so one that hangs cannot eat the others' time.
set -uo pipefail
cd "$(dirname "$0")/.."
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv || true
status=0
timeout 200 python3 -m benchmarks.gpu --precision f64 || status=$?
timeout 150 python3 -m benchmarks.gpu --precision f32 || status=$?
timeout 100 python3 -m benchmarks.gpu --packed 32,256 || status=$?
timeout 150 python3 -m pytest -q -p no:cacheprovider --arch gpu -m "not slow" -x \
    > benchmarks/results/gpu_tests.log 2>&1 || status=$?
tail -5 benchmarks/results/gpu_tests.log
exit $status
