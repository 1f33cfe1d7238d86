"""The Taichi arch the suite runs on: ``pytest --arch cpu|gpu`` (default cpu).

Tests build their simulations with ``arch=ARCH``; the root conftest sets
``T1TAICHI_TEST_ARCH`` from the option before any test module is imported, and the processes
the tests start inherit it.  Tests that only make sense on the CPU (bit-for-bit equality across
engines, thread counts or a resume, which GPU atomics do not promise) carry the ``cpu_only``
mark and are skipped on a GPU.
"""

import os

ARCH = os.environ.get("T1TAICHI_TEST_ARCH", "cpu")
