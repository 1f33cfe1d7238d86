"""Error against run time of the integrators (issue #8): ``python3 -m benchmarks.accuracy.run``.

One module per case — :mod:`.junction` (a), :mod:`.hex_deterministic` (b), :mod:`.hex_noise`
(c) and :mod:`.hex_t1` (d) on the runs of :mod:`.ensemble`, :mod:`.timing` (cost per step) —
plus :mod:`.report`, which writes docs/ACCURACY.md and docs/figures/accuracy_*.png.
"""
