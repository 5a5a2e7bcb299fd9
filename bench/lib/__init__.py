"""What the bench scripts share, one module a concept:

- :mod:`bench.lib.provenance`: where and from what a benchmark ran (CPU, load, commit);
- :mod:`bench.lib.tables`: rows to CSV, LIGGGHTS' numeric text tables;
- :mod:`bench.lib.scenes`: the named bench scenes (the small T61 sheet);
- :mod:`bench.lib.runs`: running a case or a deck and timing it;
- :mod:`bench.lib.series`: a run's metric series and windows over them, from engine.results;
- :mod:`bench.lib.ensembles`: ensembles of seeds, their means, standard errors and comparisons;
- :mod:`bench.lib.sweep`: the stability sweep's scenes, runs and verdicts (three scripts use them);
- :mod:`bench.lib.decks`: stock-LIGGGHTS decks of the bench scenes (bench_bond_cost), on engine.deck.

The scripts put the repository on ``sys.path`` and import ``bench.lib.X``; so do the tests.
"""
