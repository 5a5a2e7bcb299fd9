"""bench_accuracy in parts: its runs (:mod:`.runs`), statistics (:mod:`.stats`) and report
(:mod:`.report`)."""
