"""``--cluster ADDRESS``: a sweep's tasks on an existing Dask distributed scheduler (``pip install
'hovercraft-gs[cluster]'``).  Imported only when ``--cluster`` is given: dask's import costs about a second.

Each task goes to the cluster as plain data (:class:`groundstation.sweep.grid.Task`'s fields); the workers run
:func:`groundstation.sweep.engine.run_task`, so they need this project installed (the same version), and a
mission file's data files are found there beside the mission's path or in the workers' ``missions/``.  A
task's result is the same on a cluster worker as in a local worker process (the run is deterministic)."""
from __future__ import annotations

from ..errors import UserError

CONNECT_TIMEOUT_S = 10.0
_clients: dict = {}


def _distributed():
    try:
        import distributed
    except ImportError:
        raise UserError("--cluster: needs Dask distributed (pip install 'hovercraft-gs[cluster]')",
                        exit_code=1) from None
    return distributed


def connect(address: str, timeout_s: float = CONNECT_TIMEOUT_S):
    """A ``distributed.Client`` on ``address`` (one per address and process), or a one-line error (exit 1)
    within ``timeout_s``."""
    if not isinstance(address, str) or not address.strip() or any(c.isspace() for c in address):
        raise UserError(f"--cluster {address!r}: give a scheduler address, e.g. tcp://127.0.0.1:8786")
    if address in _clients:
        return _clients[address]
    distributed = _distributed()
    import logging

    for name in ("distributed", "distributed.client", "distributed.comm"):
        logging.getLogger(name).setLevel(logging.CRITICAL)   # its connection retries would print tracebacks
    try:
        client = distributed.Client(address, timeout=timeout_s, set_as_default=False)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise UserError(f"--cluster {address}: cannot reach the scheduler within {timeout_s:g} s: {reason}",
                        exit_code=1) from None
    _clients[address] = client
    return client


def check_address(address: str, timeout_s: float = CONNECT_TIMEOUT_S) -> None:
    """Connect now (before any output exists)."""
    connect(address, timeout_s)


def run_on_cluster(tasks, address: str, finish, *, connect_timeout_s: float = CONNECT_TIMEOUT_S) -> None:
    """Submit every task to the cluster at ``address``; ``finish(result)`` as each completes."""
    from .engine import run_task

    distributed = _distributed()
    client = connect(address, connect_timeout_s)
    payload = [t if isinstance(t, dict) else dict(t.__dict__) for t in tasks]
    futures = client.map(run_task, payload, pure=False, key=[f"hover-sweep-run-{p['run']}-{id(payload)}"
                                                               for p in payload])
    try:
        for fut in distributed.as_completed(futures, loop=client.loop):
            finish(fut.result())
    except BaseException:
        client.cancel(futures)
        raise


def close_all() -> None:
    for c in list(_clients.values()):
        try:
            c.close()
        except Exception:  # noqa: BLE001 - closing a client whose scheduler went away
            pass
    _clients.clear()
