"""``rubble serve``: the API on uvicorn, optionally with a private Redis and one worker process beside it."""

from __future__ import annotations

import contextlib
import signal
import sys
from types import FrameType
from urllib.parse import SplitResult, urlsplit

from jobs.settings import SettingsError, load_settings


def _exit_on_sigterm(_sig: int, _frame: FrameType | None) -> None:
    # uvicorn re-raises the signal it shut down on once it is done; as SystemExit it unwinds the
    # ExitStack below, so the worker and the private Redis are stopped too (the default action of
    # SIGTERM would end this process and leave them running).
    raise SystemExit(0)


def serve(
    host: str | None = None, port: int | None = None, start_redis: bool = False, start_worker: bool = False
) -> int:
    import uvicorn

    from jobs import local
    from service.app import create_app

    given = {k: v for k, v in {"host": host, "port": port}.items() if v is not None}
    try:
        settings = load_settings(**given)
    except SettingsError as exc:
        print("rubble serve: invalid settings:\n  " + str(exc).replace("\n", "\n  "), file=sys.stderr)
        return 2
    with contextlib.ExitStack() as stack:
        url = urlsplit(settings.redis_url)
        local_broker = url.hostname in ("127.0.0.1", "localhost")
        if start_redis and local_broker and not local.port_open(url.port or 6379):
            stack.enter_context(local.redis_server(url.port or 6379))
            print(
                f"rubble serve: started a redis-server of its own on port {url.port or 6379}", file=sys.stderr
            )
        else:
            print(f"rubble serve: using the Redis already at {_without_password(url)}", file=sys.stderr)
        try:
            app = create_app(settings)
        except Exception as exc:
            print(f"rubble serve: cannot start: {str(exc).splitlines()[0]}", file=sys.stderr)
            return 2
        if start_worker:
            log = settings.data_dir / "worker.log"
            w = local.WorkerProcess(local.worker_env(settings), "worker1", log)
            stack.callback(w.stop)
            print(f"rubble serve: started a worker ({w.name}), log in {log}", file=sys.stderr)
        base = f"http://{settings.host}:{settings.port}"
        print(f"rubble viewer on {base}/ui/", flush=True)
        print(f"rubble API on {base}/api/v1  (docs: {base}/api/v1/docs)", flush=True)
        previous = signal.signal(signal.SIGTERM, _exit_on_sigterm)
        stack.callback(signal.signal, signal.SIGTERM, previous)
        uvicorn.run(app, host=settings.host, port=settings.port, log_level="info")
    return 0


def _without_password(url: SplitResult) -> str:
    """The broker's URL as it may be printed: no password."""
    host = url.hostname or ""
    return f"{url.scheme}://{host}{f':{url.port}' if url.port else ''}{url.path}"
