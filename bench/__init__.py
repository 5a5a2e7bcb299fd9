"""rubble's benchmarks: one script per study (``bench_*.py``, each run as ``python bench/bench_X.py``),
the helpers they share in :mod:`bench.lib`, and the parts of the larger studies in their own packages
(:mod:`bench.reproduction`, :mod:`bench.accuracy`). bench/README.md lists the studies."""
