"""Settings for the whole suite.

The suite is bound by compiling Taichi kernels (each phase and feature set compiles the step
kernel once per process, ≈ 23 s with Taichi's full optimisation on two cores and a cold cache).
``T1TAICHI_FAST_COMPILE`` (:func:`t1taichi.engine.runtime.fast_compile`) makes that ≈ 4×
faster with the same numbers; it is set here for this process and the processes the tests
start, unless the environment sets it already.
``tests/engine/test_engines.py::test_fast_compile_gives_the_same_bits`` checks the equality.

``--arch cpu|gpu`` chooses the Taichi arch of every simulation the tests build
(:mod:`tests.arch`).
"""

import os

import pytest

os.environ.setdefault("T1TAICHI_FAST_COMPILE", "1")


def pytest_addoption(parser):
    parser.addoption("--arch", choices=("cpu", "gpu"), default="cpu",
                     help="Taichi arch of the simulations under test (default cpu)")


def pytest_configure(config):
    os.environ["T1TAICHI_TEST_ARCH"] = config.getoption("--arch")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--arch") == "cpu":
        return
    skip = pytest.mark.skip(reason="bit-for-bit equality is a CPU property (--arch gpu)")
    for item in items:
        if "cpu_only" in item.keywords:
            item.add_marker(skip)
