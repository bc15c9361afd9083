"""Sweep chunks on a Dask cluster (the only module importing dask / distributed).

Each task runs one chunk on one thread and returns its rows to the driver, which writes them;
workers need no shared file system. A result depends on (seed, index) only, so the table equals
the local run's bit for bit.
"""

from __future__ import annotations

import uuid
from collections.abc import Callable, Sequence
from typing import Any

from ..errors import FunnelMjError
from .params import Columns
from .plan import SweepPlan, run_chunk


def run_chunks_dask(
    plan: SweepPlan,
    chunks: Sequence[int],
    on_chunk: Callable[[int, Columns], None],
    *,
    address: str | None = None,
    local_workers: int | None = None,
    processes: bool = True,
) -> None:
    """Run ``chunks`` of ``plan`` on Dask; ``on_chunk(index, rows)`` as each one finishes.

    Args:
        plan: the sweep.
        chunks: chunk indices to run.
        on_chunk: called in the driver, in completion order.
        address: scheduler address of a running cluster (``tcp://host:8786``).
        local_workers: start a ``LocalCluster`` with this many single-threaded workers instead.
        processes: LocalCluster workers are processes (True) or threads in this process.

    Raises:
        FunnelMjError: neither or both of ``address`` and ``local_workers``, or no scheduler at
            ``address``.
    """
    from dask.distributed import Client, LocalCluster, as_completed

    if (address is None) == (local_workers is None):
        raise FunnelMjError("give exactly one of --dask ADDRESS and --dask-local K")
    cluster: Any = None
    if local_workers is not None:
        cluster = LocalCluster(
            n_workers=int(local_workers),
            threads_per_worker=1,
            processes=processes,
            dashboard_address=None,
        )
    try:
        client = Client(cluster if cluster is not None else address, timeout="20s")
    except OSError as exc:
        if cluster is not None:
            cluster.close()
        raise FunnelMjError(f"--dask {address}: no Dask scheduler reachable ({exc})") from None
    token = uuid.uuid4().hex[:8]
    try:
        futures = [
            client.submit(run_chunk, plan, c, 1, key=f"funnel-mj-sweep-{token}-{c}", pure=False)
            for c in chunks
        ]
        for fut in as_completed(futures):
            index, rows = fut.result()
            on_chunk(index, rows)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
