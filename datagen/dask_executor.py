"""Dask executor of the dataset generator: ``python -m datagen executor=dask [dask.*=...]``.

Each missing shard is one Dask task (``shard_size`` consecutive instances, the blocks of the
processes executor; instances draw from ``default_rng([seed, index])``), so the dataset is the
same bytes whichever executor or worker count made it. The task is pure: it reads nothing but its
arguments, and it either writes its shard into ``<out>.parts/`` (``dask.write=workers``: atomic
rename, then the SHA-256 sidecar, as in :func:`datagen.generate.write_shard`) or returns its arrays
for this process to write (``dask.write=client``). Running a task twice (Dask resubmits the
unfinished tasks of a lost worker) writes the same bytes again; a worker killed mid-write leaves a
temporary file that no reader takes for a shard. Resume is the generator's: shards with a valid
checksum are never submitted.

Without ``dask.address`` a :class:`distributed.LocalCluster` (processes, one thread each) is
started and closed; with one, the running scheduler is used (and left running). Shards are
submitted a few at a time (twice the workers' threads, re-read as workers come and go), so the
scheduler and, with ``write=client``, the memory hold a bounded number of shards whatever N is.
"""

from __future__ import annotations

import contextlib
import logging
import sys
import time
from pathlib import Path

from omegaconf import OmegaConf

from gearsim import ParameterError
from gearsim._io import WriteError

from .generate import compute_shard, config_from_yaml, shard_problem, write_shard

__all__ = ["map_shards", "shard_task"]


def shard_task(cfg_yaml: str, shard: int, parts):
    """Compute shard ``shard``; write it into ``parts`` and return None, or (parts None) return
    its arrays. Runs on a Dask worker."""
    cfg = config_from_yaml(cfg_yaml)
    data = compute_shard(cfg, shard)
    if parts is None:
        return data
    write_shard(cfg, shard, data, Path(parts))
    return None


class _NotAScheduler(Exception):
    """What answered at an address did not reply as a Dask scheduler does."""


async def _identify(address: str, timeout: float, connection_args: dict):
    """The reply of ``address`` to an ``identity`` request, within ``timeout`` s in all
    (connection, handshake and reply); :class:`_NotAScheduler` where the connection is made
    but what answers is no scheduler."""
    import asyncio

    from distributed.comm import connect

    async def ask():
        comm = await connect(address, timeout=timeout, **connection_args)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        except (OSError, asyncio.TimeoutError):
            raise
        except Exception as exc:  # noqa: BLE001 - whatever a foreign service sends back
            raise _NotAScheduler(f"{type(exc).__name__}: {exc}") from None
        finally:
            comm.abort()

    return await asyncio.wait_for(ask(), timeout)


def _connect(address: str, timeout: float):
    """A client of the scheduler at ``address``, or a ParameterError naming ``dask.address``.

    The address is asked who it is first, under ``timeout`` in all: a ``Client`` has no
    deadline of its own where something other than a scheduler accepts the connection (a
    dashboard port, another service). The request uses the security settings of the Dask
    config (``distributed.comm.tls.*``), as the client does, and runs in a thread of its
    own, so that it also works where this thread runs an event loop (a notebook)."""
    import asyncio
    from concurrent.futures import ThreadPoolExecutor

    from distributed import Client
    from distributed.security import Security

    def unreachable(why):
        return ParameterError(
            f"dask.address {address!r}: no Dask scheduler answered within {timeout:g} s "
            f"(dask.connect_timeout; {why}); start one with `dask scheduler`, or leave "
            "dask.address unset for a local cluster")

    security = Security()
    try:
        with ThreadPoolExecutor(1) as pool:
            reply = pool.submit(asyncio.run, _identify(
                address, timeout, security.get_connection_args("client"))).result()
    except (OSError, TimeoutError, asyncio.TimeoutError) as exc:
        raise unreachable(f"{type(exc).__name__}: {exc}") from None
    except _NotAScheduler as exc:
        raise unreachable(f"what answered is no scheduler: {exc}") from None
    except ValueError as exc:
        raise ParameterError(f"dask.address {address!r} is not a scheduler address "
                             f"(tcp://HOST:PORT): {exc}") from None
    except Exception as exc:  # noqa: BLE001 - e.g. tls:// without distributed.comm.tls set
        raise unreachable(f"the connection failed: {type(exc).__name__}: {exc}") from None
    if not isinstance(reply, dict) or reply.get("type") != "Scheduler":
        kind = reply.get("type") if isinstance(reply, dict) else type(reply).__name__
        raise unreachable(f"what answered is no scheduler but {kind!r}")
    try:
        return Client(address, timeout=timeout, set_as_default=False, security=security)
    except (OSError, TimeoutError) as exc:
        raise unreachable(f"{type(exc).__name__}: {exc}") from None


def _local_cluster(n_workers: int):
    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=logging.ERROR)
    try:
        return cluster, Client(cluster, set_as_default=False)
    except BaseException:
        cluster.close()
        raise


class _Window:
    """How many shards may be in flight: twice the cluster's threads (at least 2), re-read at
    most once a second so that workers joining or leaving change it."""

    def __init__(self, client):
        self.client, self.t, self.value = client, -1.0, 2

    def __call__(self) -> int:
        now = time.monotonic()
        if now - self.t > 1.0:
            self.t = now
            self.value = max(2, 2 * sum(self.client.nthreads().values()))
        return self.value


def map_shards(cfg, todo, parts: Path, done) -> None:
    """Compute and write the shards ``todo`` on Dask; ``done(shard)`` as each is on disk."""
    try:
        from dask.base import tokenize
        from distributed import as_completed
        from distributed.comm.core import CommClosedError
        from distributed.scheduler import KilledWorker
    except ImportError:
        raise ParameterError("executor=dask needs dask and distributed: pip install -e "
                             "'.[scale]' (or choose executor=processes)") from None
    import asyncio
    import concurrent.futures
    cancelled = (concurrent.futures.CancelledError, asyncio.CancelledError)
    try:  # distributed >= 2024.6 (dask/distributed#8705); before it, the two above
        from distributed.client import FutureCancelledError
        cancelled += (FutureCancelledError,)
    except ImportError:
        pass
    if not todo:
        return
    d = cfg.dask
    cfg_yaml = OmegaConf.to_yaml(cfg)
    on_workers = d.write == "workers"
    target = str(parts.resolve()) if on_workers else None
    with contextlib.ExitStack() as stack:
        log = logging.getLogger("distributed")  # Hydra's root logger would print its INFO lines
        stack.callback(log.setLevel, log.level)
        log.setLevel(logging.WARNING if d.address else logging.ERROR)
        if d.address:
            client = _connect(str(d.address), float(d.connect_timeout))
            stack.callback(client.close)
            n = len(client.nthreads())
            print(f"dask: scheduler {d.address}, {n} workers now"
                  + ("; the shards wait for workers to join" if n == 0 else ""),
                  file=sys.stderr)
        else:
            cluster, client = _local_cluster(int(d.n_workers or cfg.workers))
            stack.callback(cluster.close)
            stack.callback(client.close)
        token = tokenize(cfg_yaml, target, d.write)
        pending = sorted(todo)
        shard_of = {}
        futures = as_completed(loop=client.loop)
        window = _Window(client)

        def top_up():
            while pending and len(shard_of) < window():
                s = pending.pop(0)
                fut = client.submit(shard_task, cfg_yaml, s, target,
                                    key=f"gearsim-shard-{s:05d}-{token}")
                shard_of[fut.key] = s
                futures.add(fut)

        top_up()
        for fut in futures:
            s = shard_of.pop(fut.key)
            try:
                result = fut.result()
            except KilledWorker as exc:
                raise ParameterError(
                    f"shard {s}: Dask workers died while running it too many times "
                    f"(distributed.scheduler.allowed-failures): {exc}; the shards done so far "
                    "are kept, run the same command again to resume") from None
            except cancelled:
                raise ParameterError(f"shard {s}: the Dask task was cancelled (scheduler "
                                     "restarted or client lost); run again to resume") from None
            except CommClosedError as exc:
                raise ParameterError(f"shard {s}: the connection to the Dask scheduler was "
                                     f"lost ({exc}); the shards done so far are kept, run the "
                                     "same command again to resume") from None
            except OSError as exc:
                if on_workers:
                    raise ParameterError(
                        f"shard {s}: a Dask worker could not write under {target}: {exc}; "
                        "with dask.write=workers that folder must be on a filesystem every "
                        "worker shares (or use dask.write=client)") from None
                raise ParameterError(f"shard {s}: the task failed on a Dask worker: "
                                     f"{type(exc).__name__}: {exc}") from None
            except WriteError as exc:  # a full disk or a folder it cannot write
                raise WriteError(f"shard {s}: {exc}" + (
                    "; with dask.write=workers that folder must be on a filesystem every "
                    "worker shares (or use dask.write=client)" if on_workers else "")) from None
            except ParameterError as exc:  # a config a worker refused: as the processes say
                raise ParameterError(f"shard {s}: {exc}") from None
            except Exception as exc:  # noqa: BLE001 - raised in the task, on a worker
                raise ParameterError(f"shard {s}: the task failed on a Dask worker: "
                                     f"{type(exc).__name__}: {exc}; the shards done so far "
                                     "are kept, run the same command again to resume") from None
            if on_workers:
                why = shard_problem(cfg, s, parts)
                if why is not None:
                    raise ParameterError(
                        f"shard {s} was written by a Dask worker but {parts} does not hold it "
                        f"here ({why}): dask.write=workers needs <out>.parts/ on a "
                        "filesystem shared by the workers and this process (or use "
                        "dask.write=client)")
            else:
                write_shard(config_from_yaml(cfg_yaml), s, result, parts)
            fut.release()
            done(s)
            top_up()
