"""Settings for the whole suite.

The suite is bound by compiling Taichi kernels (each phase and feature set compiles the step
kernel once per process, ≈ 23 s with Taichi's full optimisation on two cores and a cold cache).
``T1TAICHI_FAST_COMPILE`` (:func:`t1taichi.engine.runtime.fast_compile`) makes that ≈ 4×
faster with the same numbers; it is set here for this process and the processes the tests
start, unless the environment sets it already.
``tests/engine/test_engines.py::test_fast_compile_gives_the_same_bits`` checks the equality.
"""

import os

os.environ.setdefault("T1TAICHI_FAST_COMPILE", "1")
