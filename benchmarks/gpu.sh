#!/usr/bin/env bash
# The GPU checks, as one prepared script for a lent CUDA machine (about 10 minutes in all).
#
#   bash benchmarks/gpu.sh            # from the repository root, after `bash scripts/bootstrap.sh`
#
# 1. the test suite on the GPU without the slow tests (pytest --arch gpu);
# 2. µs/step of hexagonal patches of 10⁴, 10⁵, 10⁶ cells in f64 (benchmarks/gpu.py);
# 3. 32 and 256 packed hexagonal scenes against one lone run;
# 4. the sizes again in f32 (the meshes are cached by step 2).
# Results: benchmarks/results/gpu_f64.json, gpu_f32.json, gpu_packed.json and gpu_tests.log.
# Each step has its own time limit, so one that hangs cannot eat the others' time.
set -uo pipefail
cd "$(dirname "$0")/.."
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv || true
status=0
# the suite first (correctness matters most), then the sizes; each writes as it goes
timeout 150 python3 -m pytest -q -p no:cacheprovider -n 8 --arch gpu -m "not slow" \
    > benchmarks/results/gpu_tests.log 2>&1 || status=$?
tail -5 benchmarks/results/gpu_tests.log
timeout 250 python3 -m benchmarks.gpu --precision f64 || status=$?
timeout 60 python3 -m benchmarks.gpu --packed 32,256 || status=$?
timeout 150 python3 -m benchmarks.gpu --precision f32 || status=$?
exit $status
