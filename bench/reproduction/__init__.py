"""bench_reproduction in parts: the run folders and their quantities (:mod:`.runs`), the figures
(:mod:`.figures`) and the report page (:mod:`.report`); the checks and the command line stay in the script."""
