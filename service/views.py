"""What the API shows of a case: its public view (schemas.Case), its links, its metrics as CSV."""

from __future__ import annotations

import csv
import io

from jobs.db import Case, aware
from service import schemas

PREFIX = "/api/v1"


def case_links(case_id: str) -> dict[str, str]:
    base = f"{PREFIX}/cases/{case_id}"
    return {
        "self": base,
        "cancel": f"{base}/cancel",
        "events": f"{base}/events",
        "metrics": f"{base}/metrics",
        "artifacts": f"{base}/artifacts",
        "results": f"{base}/artifacts/results.h5",
    }


def case_view(c: Case, cached: bool = False, with_spec: bool = True) -> schemas.Case:
    est = schemas.Estimate(**c.estimate) if c.estimate else None
    return schemas.Case(
        id=c.id,
        name=c.name,
        preset=c.preset,
        status=c.status,
        spec_hash=c.spec_hash,
        created_at=aware(c.created_at),
        started_at=aware(c.started_at),
        finished_at=aware(c.finished_at),
        heartbeat_at=aware(c.heartbeat_at),
        worker=c.worker,
        attempts=c.attempts,
        cancel_requested=c.cancel_requested,
        progress=schemas.Progress(
            fraction=c.fraction,
            step=c.step,
            total_steps=c.total_steps,
            sim_time_s=c.sim_time_s,
            wall_s=c.wall_s,
            eta_s=c.eta_s,
        ),
        estimate=est,
        error=c.error,
        note=c.note,
        final_metrics=c.final_metrics,
        cached=cached,
        links=case_links(c.id),
        spec=c.spec if with_spec else None,
    )


def metrics_csv(series: dict[str, list[float]], units: dict[str, str]) -> str:
    """The metric series as CSV: a header ``name (unit)``, time first, one row per output step."""
    names = ["time"] + [k for k in series if k != "time"]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([f"{n} ({units.get(n, '')})" if units.get(n) else n for n in names])
    for row in zip(*(series[n] for n in names)):
        w.writerow([repr(float(v)) for v in row])
    return buf.getvalue()
