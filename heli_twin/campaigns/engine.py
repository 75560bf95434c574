"""Runs a campaign's cases on Dask distributed: a LocalCluster by default, a scheduler by address.

The client does the shared offline work first (``Campaign.prepare``: every explicit law solved
once, into the cache keyed by the problem's digest), then submits one task per case.  Rows are
streamed to the ResultStore as cases finish; a case that raises is recorded with its error;
a worker that dies mid-case loses nothing (Dask runs its task again elsewhere).  Nothing here
is a pool of our own: scheduling, retries and the workers are Dask's.
"""

from __future__ import annotations

import logging
import os
import sys
import time
from pathlib import Path

from controllers.errors import CampaignError
from heli_twin.campaigns.store import CSV_NAME, ResultStore

log = logging.getLogger(__name__)

CONNECT_TIMEOUT_S = 10.0  #: how long to wait for an external scheduler


def connect(scheduler: str | None = None, workers: int | None = None):
    """(client, cluster): a client of the scheduler at ``scheduler``, else of a new LocalCluster
    with ``workers`` single-threaded worker processes (default one per core); cluster is None
    for an external scheduler."""
    import dask
    from distributed import Client, LocalCluster

    if not log.isEnabledFor(logging.INFO):  # Dask's own INFO lines only with -v
        logging.getLogger("distributed").setLevel(logging.WARNING)
    if workers is not None and workers <= 0:
        raise CampaignError(f"--workers must be a positive number of worker processes, got {workers}")
    if scheduler:
        try:
            return Client(scheduler, timeout=CONNECT_TIMEOUT_S), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise CampaignError(f"cannot reach the Dask scheduler at {scheduler!r} within "
                                f"{CONNECT_TIMEOUT_S:g} s ({type(exc).__name__}: {exc}); start one with "
                                "`dask scheduler` or leave --scheduler out for a local cluster") from None
    n = workers or os.cpu_count() or 1
    # without Dask's statistical profiler: it samples the task thread's stack every 10 ms under
    # the GIL, and the closed loop (Python driving MuJoCo) ran 28 % slower as a task than called
    # in the same worker process (1.74 s against 1.35 s for two interference runs)
    with dask.config.set({"distributed.worker.profile.enabled": False}):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                               silence_logs=logging.ERROR)
    return Client(cluster), cluster


def run_case(name: str, options: dict, case: dict) -> list[dict]:
    """One case on a worker: the campaign rebuilt from (name, options), its rows."""
    from heli_twin.campaigns import make

    return make(name, **options).run_case(case)


def _progress(total: int, enabled: bool | None):
    enabled = sys.stderr.isatty() if enabled is None else enabled
    if not enabled or total == 0:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="case", desc="campaign", file=sys.stderr)


def _page(campaign, summary: dict, figures: list, out: Path) -> Path:
    """The campaign's index.html: summary, figures and every row of results.csv."""
    from heli_twin import page

    rig = str(campaign.options.get("profile") or "paper")
    if campaign.options.get("rig") is not None:
        rig += " (nominal rig from a --params file)"
    info = page.provenance(rig, None, campaign=campaign.name)
    return page.campaign_page(out, name=campaign.name, table_text=campaign.table(summary), summary=summary,
                              figures=figures, info=info, results_csv=CSV_NAME)


def execute(campaign, out: str | Path, *, workers: int | None = None, scheduler: str | None = None,
            resume: bool = False, progress: bool | None = None, client=None) -> dict:
    """Run ``campaign``'s cases (those not on disk when ``resume``) and write its outputs into
    ``out``; returns the summary.  ``client``: an existing distributed Client (then ``workers``
    and ``scheduler`` are not used)."""
    from distributed import as_completed

    store = ResultStore(out, campaign.columns, campaign.name)  # an unusable folder fails here
    cases = campaign.cases()
    done = store.finished() if resume else set()
    todo = [c for c in cases if c["case"] not in done]
    own = client is None
    cluster = None
    if own:
        client, cluster = connect(scheduler, workers)
    t0 = time.perf_counter()
    try:
        store.start(done)
        campaign.prepare()
        n_workers = len(client.scheduler_info().get("workers", {}))
        log.info("campaign %s: %d cases to run (%d on disk) on %d workers", campaign.name, len(todo),
                 len(done), n_workers)
        futures = {client.submit(run_case, campaign.name, campaign.options, case, pure=False): case
                   for case in todo}
        bar = _progress(len(todo), progress)
        try:
            for fut in as_completed(futures):
                case = futures[fut]
                try:
                    rows = fut.result()
                except Exception as exc:  # the whole task failed (not one run): record it, go on
                    rows = campaign.error_rows(case, exc)
                store.append(rows)
                fut.release()
                if bar is not None:
                    bar.update(1)
        finally:
            if bar is not None:
                bar.close()
        rows = store.finish_rows()
        summary = campaign.summary(rows)
        summary.update(campaign=campaign.name, options=campaign.options, cases=len(cases),
                       ran_now=len(todo), from_disk=len(done), workers=n_workers,
                       campaign_wall_s=time.perf_counter() - t0)
        store.write_summary(summary)
        figures = campaign.plots(rows, Path(out))
        summary["page"] = str(_page(campaign, summary, figures, Path(out)))
        return summary
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()
