"""Running embarrassingly parallel stages on a Dask cluster (``--cluster``; extra ``[cluster]``).

``--cluster local:N`` starts a ``distributed.LocalCluster`` of N single-threaded worker processes
on this machine; ``--cluster tcp://HOST:PORT`` connects to a running scheduler (``dask scheduler``
plus ``dask worker`` processes, or dask-jobqueue / dask-kubernetes). Workers must see the same
files as the driver at the same paths (shared storage for scene folders, patch work folders and
the eval cache); see docs/cluster.md.

Contract of a task (``render``: one image; ``make-patches``: one image's keypoints, a chunk of
pairs, one image's patches; ``eval stereo``: one image's features, a chunk of pairs):

* a task is a module-level function of small picklable arguments (paths, a config, indices);
  it loads what it needs from disk and caches it per worker process (:func:`worker_cache`);
* it either returns its result to the driver, or writes its own files atomically (render);
  a killed worker therefore leaves no partial output, and the scheduler reruns its tasks
  (``retries``; a task whose worker died is rescheduled by Dask itself);
* the driver merges results in a fixed order (by image or pair index), never in completion order,
  so the output does not depend on the number of workers or on scheduling.
"""

from __future__ import annotations

import os
from collections import OrderedDict
from contextlib import contextmanager

from .errors import UserError

RETRIES = 3
_CACHE: OrderedDict = OrderedDict()


def parse_cluster(spec: str) -> tuple[str, object]:
    """``local:N`` → ("local", N); ``tcp://HOST:PORT`` (or tls://, ws://…) → ("address", spec)."""
    s = str(spec).strip()
    if s.startswith("local:"):
        try:
            n = int(s[6:])
        except ValueError:
            n = 0
        if n < 1:
            raise UserError(f"--cluster {spec!r}: local:N needs a worker count N ≥ 1")
        return "local", n
    if "://" in s and s.split("://", 1)[1]:
        return "address", s
    raise UserError(f"--cluster {spec!r}: use local:N (N worker processes here) or tcp://HOST:PORT (a scheduler)")


def check_cluster(spec) -> None:
    """Refuse a bad ``--cluster`` value (or a missing dask.distributed) before any output is touched."""
    if spec is None:
        return
    _import_distributed()
    if isinstance(spec, str):
        parse_cluster(spec)


def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise UserError("--cluster needs dask.distributed: pip install 'didymosnet[cluster]'") from None
    return distributed


@contextmanager
def client_for(spec, log=print):
    """A ``distributed.Client`` for ``spec`` (a string as :func:`parse_cluster`, or a Client, used as
    it is and not closed). Prints the dashboard link when there is one."""
    distributed = _import_distributed()
    if isinstance(spec, distributed.Client):
        yield spec
        return
    kind, val = parse_cluster(spec)
    cluster = None
    try:
        if kind == "local":
            cluster = distributed.LocalCluster(
                n_workers=val, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=40
            )
            client = distributed.Client(cluster)
        else:
            client = distributed.Client(val, timeout="30s")
    except (OSError, TimeoutError) as e:
        raise UserError(f"--cluster {spec}: cannot connect ({type(e).__name__}: {str(e).splitlines()[0][:120]})") from None
    try:
        link = getattr(client, "dashboard_link", None)
        n = len(client.scheduler_info().get("workers", {}))
        log(f"cluster: {n} workers at {client.scheduler.address}" + (f", dashboard {link}" if link else ""))
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_tasks(client, fn, args_list: list[tuple], desc: str, progress: bool = True, unit: str = "task"):
    """Submit ``fn(*args)`` for every ``args`` of ``args_list``; yield ``(index, result)`` as tasks
    finish (the caller orders them). A task's exception is raised here, after the others are cancelled."""
    distributed = _import_distributed()
    from tqdm import tqdm

    futs = {}
    for k, args in enumerate(args_list):
        f = client.submit(
            fn, *args, pure=False, retries=RETRIES, key=f"{desc.replace(' ', '-')}-{k}-{os.getpid()}-{id(args_list)}"
        )
        futs[f] = k
    bar = tqdm(total=len(futs), desc=desc, disable=not progress, leave=False, unit=unit)
    try:
        for f in distributed.as_completed(list(futs)):
            yield futs[f], f.result()
            bar.update()
            f.release()
    except BaseException:
        client.cancel(list(futs))
        raise
    finally:
        bar.close()


def worker_cache(key, build, size: int = 64):
    """A per-process LRU cache of loaded objects (scenes, depth maps, extractors) for tasks."""
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    v = build()
    _CACHE[key] = v
    while len(_CACHE) > size:
        _CACHE.popitem(last=False)
    return v
