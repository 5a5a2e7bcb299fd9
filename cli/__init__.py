"""Front ends of rubble above the engine, the service and the worker.

    cli.main    the ``rubble`` command line: engine verbs (run, show, verify, ...), the service's
                (serve, worker) and the client's (submit, status, wait, fetch, sweep).
    cli.client  a small typed client of the REST API.

It sits at the top so that ``engine`` imports nothing above it (engine <- worker/service <- cli).
"""
