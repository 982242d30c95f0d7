"""A campaign: a study's time-domain runs on a Dask cluster, streamed into a resumable dataset.

:func:`run_campaign` sorts the :class:`~heavecomp.operability.study.RunTask` s by
run_id, groups them in batches (:func:`choose_batch_size`) and submits one Dask task
per batch, :func:`~heavecomp.operability.study.run_batch` on a worker, to an
in-process ``LocalCluster`` (one single-threaded worker process per core) or to an
existing cluster (``scheduler="tcp://host:8786"``). Each task carries its seeds,
so a row is the same wherever it runs, and is submitted with ``pure=False``: Dask
must not merge two calls that look alike.

Finished batches come back with ``as_completed`` and go, one Parquet file each, into
``OUT/runs/`` (:mod:`heavecomp.operability.store`: atomic writes, a manifest). With
``resume=True`` the runs already there are skipped and counted as reused; a campaign
killed at any moment (Ctrl-C, SIGKILL, a lost worker) and resumed loses nothing and
repeats nothing. A worker lost mid-batch is replaced (LocalCluster's nanny restarts
it) and Dask reruns its batch elsewhere; a batch that raises is retried twice.

pyarrow and dask.distributed (the ``scale`` extra) are imported only when a campaign
runs.

Running on a real cluster: start ``dask scheduler`` on one machine and ``dask worker
tcp://SCHEDULER:8786 --nthreads 1 --nworkers N`` on the others (each with this
heavecomp version installed), or let ``dask-jobqueue`` submit them as SLURM/PBS jobs,
and pass the scheduler's address. The client writes the dataset, so ``OUT`` needs
to be on the client's disk only.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from heavecomp._validation import HeavecompInputError
from heavecomp.operability import store
from heavecomp.operability.study import RunTask, run_batch

__all__ = ["CampaignResult", "run_campaign", "read_runs", "choose_batch_size", "estimated_run_s",
           "plan_batches", "Batch", "ProgressCallback", "check_resume"]

read_runs = store.read_runs

#: ``progress(done_runs, total_runs, rate_runs_per_s, eta_s)``; rate 0 and eta NaN
#: until a batch has been computed
ProgressCallback = Callable[[int, int, float, float], None]

#: a warm run's wall time [s] ~ _RUN_S0 + _RUN_S_PER_SIM_S x simulated seconds:
#: 0.04-0.10 s measured for 180 s runs and 0.04-0.06 s for 700 s ones (a 2-core
#: machine shared with other work; a worker's first run of a sea state sets up its
#: predictor, later seeds reuse it); an upper estimate
_RUN_S0, _RUN_S_PER_SIM_S = 0.05, 1e-4
#: a batch's estimated length [s]: at least the lower bound, so that Dask's 2-4 ms a
#: batch (measured on a warm worker, the Parquet write included) are < 1 %, and at
#: most the upper one, so that a lost worker loses little
_MIN_BATCH_S, _MAX_BATCH_S = 0.5, 15.0
#: batches per worker within those bounds: the last batches leave workers idle for
#: half a batch on average, ~1/(2 x 16) = 3 % of a campaign
_BATCHES_PER_WORKER = 16
#: the manifest is rewritten at most this often [s] (and after the last batch): the
#: batch files are the dataset, the manifest their index
_MANIFEST_EVERY_S = 1.0
#: seconds to wait for a scheduler, and for the first worker of an empty cluster
_CONNECT_TIMEOUT_S = 10.0
_WORKER_WAIT_S = 60.0


@dataclass(frozen=True)
class Batch:
    """A campaign's unit of Dask work.

    Attributes
    ----------
    id : str
        :func:`heavecomp.operability.store.batch_id` of its run_ids.
    tasks : tuple of RunTask
        Sorted by run_id.
    """

    id: str
    tasks: tuple[RunTask, ...]

    @property
    def run_ids(self) -> tuple[str, ...]:
        """The run_ids of its tasks, sorted."""
        return tuple(t.run_id for t in self.tasks)


@dataclass(frozen=True)
class CampaignResult:
    """What a campaign did.

    Attributes
    ----------
    rows : list of dict
        One :data:`~heavecomp.operability.study.ROW_FIELDS` row per task, sorted by
        run_id (reused rows as found on disk).
    runs : int
        Tasks in the campaign.
    reused_runs : int
        Of them, runs found on disk (``resume=True``) and not computed again.
    batches : int
        Batches computed by this call.
    reused_batches : int
        Batch files found on disk and kept.
    batch_size : int
        Runs per batch (the last batch may hold fewer); 0 when nothing was computed.
    workers : int
        Worker threads of the cluster when the batches were submitted (0: none used).
    wall_s : float
        The call's wall time [s], cluster start and dataset scan included.
    startup_s : float
        Of it, starting or reaching the cluster [s].
    compute_s : float
        From the first submission to the last batch written [s].
    run_s : float
        The computed rows' own ``wall_s`` summed [s] (a cold worker's first run
        includes loading numba's cache).
    overhead_pct : float
        ``100 (compute_s x workers - run_s) / (compute_s x workers)`` [%]: worker time
        not spent in runs (scheduling, transfers, idle workers at the end, a lost
        worker's restart); NaN when nothing was computed.
    out_dir : Path
        The campaign's folder (the dataset is in ``out_dir/runs``).
    """

    rows: list[dict[str, Any]]
    runs: int
    reused_runs: int
    batches: int
    reused_batches: int
    batch_size: int
    workers: int
    wall_s: float
    startup_s: float
    compute_s: float
    run_s: float
    overhead_pct: float
    out_dir: Path

    @property
    def runs_per_s(self) -> float:
        """Computed runs per second of the compute phase [1/s] (NaN if none)."""
        computed = self.runs - self.reused_runs
        return computed / self.compute_s if computed and self.compute_s > 0 else math.nan


def estimated_run_s(duration_s: float) -> float:
    """An upper estimate of a warm run's wall time [s] for ``duration_s`` simulated seconds."""
    return _RUN_S0 + _RUN_S_PER_SIM_S * max(duration_s, 0.0)


def choose_batch_size(n_tasks: int, workers: int, duration_s: float) -> int:
    """Runs per batch for ``n_tasks`` runs of ``duration_s`` simulated seconds each.

    About 16 batches per worker, each of 0.5 s to 15 s of estimated work
    (:func:`estimated_run_s`), never so few that a worker gets no batch, and as
    many batches as a multiple of ``workers`` where the runs allow.

    Parameters
    ----------
    n_tasks : int
        Runs to compute (>= 1).
    workers : int
        Worker threads (>= 1).
    duration_s : float
        Mean simulated time of a run [s].
    """
    est = estimated_run_s(duration_s)
    lo = math.ceil(_MIN_BATCH_S / est)
    hi = max(lo, math.floor(_MAX_BATCH_S / est))
    size = min(max(math.ceil(n_tasks / (_BATCHES_PER_WORKER * workers)), lo), hi)
    size = max(1, min(size, math.ceil(n_tasks / workers)))
    # as many batches as a multiple of the workers, of equal size: no worker is
    # left with one batch more than the others at the end
    n_batches = math.ceil(math.ceil(n_tasks / size) / workers) * workers
    return max(1, math.ceil(n_tasks / n_batches))


def plan_batches(tasks: Sequence[RunTask], batch_size: int) -> list[Batch]:
    """``tasks`` sorted by run_id and cut into batches of ``batch_size`` (deterministic)."""
    ordered = sorted(tasks, key=lambda t: t.run_id)
    out = []
    for i in range(0, len(ordered), batch_size):
        chunk = tuple(ordered[i:i + batch_size])
        out.append(Batch(store.batch_id(t.run_id for t in chunk), chunk))
    return out


def _check_args(tasks: Sequence[RunTask], workers: int | None, scheduler: str | None,
                batch_size: int | None) -> None:
    for name, value in (("workers", workers), ("batch_size", batch_size)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, int)
                                  or value < 1):
            raise HeavecompInputError(f"{name} must be a whole number >= 1, got {value!r}")
    if workers is not None and scheduler is not None:
        raise HeavecompInputError("give workers (a local cluster) or scheduler (an existing "
                                  "one), not both")
    if scheduler is not None and (not isinstance(scheduler, str) or not scheduler.strip()):
        raise HeavecompInputError(f"scheduler must be an address like tcp://host:8786, "
                                  f"got {scheduler!r}")
    bad = [t for t in tasks if not isinstance(t, RunTask)]
    if bad:
        raise HeavecompInputError(f"tasks must be RunTask objects, got {type(bad[0]).__name__}")
    ids = [t.run_id for t in tasks]
    if len(set(ids)) != len(ids):
        dup = next(i for i in ids if ids.count(i) > 1)
        raise HeavecompInputError(
            f"{len(ids) - len(set(ids))} task(s) repeat another's run (e.g. run_id {dup}): "
            "the same controller, sea, heading, seed, duration and rig")


def check_resume(out_dir: Path | str, study: Any) -> None:
    """Raise unless ``out_dir/runs/`` may be resumed by ``study`` (a
    :class:`~heavecomp.operability.identity.StudyIdentity`): it holds no batch, or the
    batches of this same study (its manifest's fingerprint).

    Raises
    ------
    HeavecompInputError
        One line: the study it holds, what differs, and what to do.
    """
    from heavecomp.operability.identity import resume_refusal

    folder = store.runs_dir(out_dir)
    if not folder.is_dir() or not any(folder.glob("batch-*.parquet")):
        return
    refusal = resume_refusal(folder, store.read_study(folder), study)
    if refusal:
        raise HeavecompInputError(refusal)


@contextlib.contextmanager
def _locked(folder: Path) -> Iterator[None]:
    """Hold ``folder/.lock`` (flock) so that two campaigns never write one dataset."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        yield
        return
    fh = open(folder / ".lock", "a+")  # held for the campaign
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise HeavecompInputError(f"{folder} is being written by another campaign; wait "
                                      "for it or choose another --out") from None
        yield
    finally:
        fh.close()  # releases the lock


@contextlib.contextmanager
def _client(workers: int | None, scheduler: str | None) -> Iterator[Any]:
    """A dask.distributed Client: of a new LocalCluster, or of the cluster at ``scheduler``."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise HeavecompInputError("campaigns need dask.distributed and pyarrow: "
                                  "pip install 'heavecomp[scale]'") from None
    cluster = None
    if scheduler is None:
        n = workers if workers is not None else (len(os.sched_getaffinity(0))
                                                 if hasattr(os, "sched_getaffinity")
                                                 else os.cpu_count() or 1)
        import logging

        # the workers' own warnings (a cancelled task, a nanny killing a worker on
        # Ctrl-C) are Dask's housekeeping, not the user's: errors only
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.ERROR,
                               preload=["heavecomp.operability._worker"])
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout=_CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as exc:
            raise HeavecompInputError(f"cannot reach the Dask scheduler {scheduler}: "
                                      f"{exc}".splitlines()[0]) from None
    try:
        if not client.nthreads():
            try:
                client.wait_for_workers(1, timeout=_WORKER_WAIT_S)
            except TimeoutError:
                raise HeavecompInputError(f"the Dask cluster at {scheduler} has no workers "
                                          f"(waited {_WORKER_WAIT_S:g} s)") from None
        if scheduler is not None:
            _check_versions(client, scheduler)
        yield client
    finally:
        with contextlib.suppress(Exception):
            client.close(timeout=5)
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close(timeout=10)


def _worker_version() -> str:
    from heavecomp import __version__

    return __version__


def _check_versions(client: Any, scheduler: str) -> None:
    """Raise unless every worker imports this heavecomp version (or rows would differ)."""
    from heavecomp import __version__

    try:
        versions = client.run(_worker_version)
    except Exception as exc:  # a worker without heavecomp
        raise HeavecompInputError(f"the workers of {scheduler} cannot run heavecomp "
                                  f"({type(exc).__name__}: {exc}); install heavecomp "
                                  f"{__version__} on them") from None
    for addr, v in sorted(versions.items()):
        if v != __version__:
            raise HeavecompInputError(f"worker {addr} runs heavecomp {v}, this client "
                                      f"{__version__}; install the same version on the cluster")


def _check_rows(batch: Batch, rows: list[dict[str, Any]]) -> None:
    got = sorted(r.get("run_id") for r in rows)
    if got != list(batch.run_ids):
        raise RuntimeError(f"batch {batch.id} came back with {len(rows)} rows whose run_ids "
                           f"do not match its {len(batch.tasks)} tasks")


def run_campaign(
    tasks: Sequence[RunTask],
    out_dir: Path | str,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    batch_size: int | None = None,
    progress: ProgressCallback | None = None,
    study: Any = None,
) -> CampaignResult:
    """Run ``tasks`` on a Dask cluster into the Parquet dataset ``out_dir/runs/``.

    Parameters
    ----------
    tasks : sequence of RunTask
        The runs (unique run_ids).
    out_dir : Path
        The campaign's folder (created); the dataset goes to ``out_dir/runs/``.
    workers : int, optional
        Worker processes of the local cluster (one thread each); default: one per
        core available. Not with ``scheduler``.
    scheduler : str, optional
        Address of an existing cluster's scheduler, e.g. ``"tcp://127.0.0.1:8786"``.
    resume : bool
        Keep the runs already in ``out_dir/runs/`` and compute only the others.
        Without it, a non-empty ``out_dir/runs/`` is an error.
    batch_size : int, optional
        Runs per Dask task; default :func:`choose_batch_size`.
    progress : callable, optional
        ``progress(done_runs, total_runs, rate_runs_per_s, eta_s)``, called once at
        the start and after each batch is written (``done_runs`` counts reused
        runs; the rate is of runs computed by this call; eta NaN while unknown).
    study : StudyIdentity, optional
        The study the tasks belong to (:mod:`heavecomp.operability.identity`),
        recorded in the manifest; with ``resume``, a dataset of another study is
        refused (:func:`check_resume`). None: nothing recorded or compared.

    Returns
    -------
    CampaignResult

    Raises
    ------
    HeavecompInputError
        Bad arguments, ``runs/`` not empty without ``resume``, ``runs/`` of another
        study with ``resume``, a dataset being written by another campaign, a
        scheduler that cannot be reached.
    KeyboardInterrupt
        Ctrl-C: the outstanding batches are cancelled and the cluster closed; the
        batches written so far stay, for ``resume=True``.
    Exception
        A batch that still fails after two retries: its error is raised (with a
        note) after the other batches have been written.

    Notes
    -----
    Resuming skips the runs on disk whatever batches they were written in, so a
    campaign may be resumed with other workers or another batch size; runs on disk
    that are not in ``tasks`` stay there (:func:`read_runs` returns them) but are
    not in the result. A run_id covers what determines a run's figures (not the
    cell's indices or probability), so a reused row carries those of the campaign
    that computed it.
    """
    t_start = time.perf_counter()
    tasks = list(tasks)
    _check_args(tasks, workers, scheduler, batch_size)
    out_dir = Path(out_dir)
    folder = store.runs_dir(out_dir)
    if not resume and folder.is_dir() and any(p.name != ".lock" for p in folder.iterdir()):
        raise HeavecompInputError(f"{folder} exists; pass --resume to continue it or choose "
                                  "another --out")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise HeavecompInputError(f"cannot create {folder}: {exc.strerror}") from None

    with _locked(folder):
        on_disk: dict[str, list[dict[str, Any]]] = {}
        if resume and study is not None:
            check_resume(out_dir, study)
        recorded = study.as_dict() if study is not None else store.read_study(folder)
        if resume:
            store.clean_temporaries(folder)
            on_disk = store.scan(folder)
        manifest = {bid: [r["run_id"] for r in rows] for bid, rows in on_disk.items()}
        store.write_manifest(folder, manifest, recorded)
        wanted = {t.run_id for t in tasks}
        found = {r["run_id"]: r for rows in on_disk.values() for r in rows
                 if r["run_id"] in wanted}
        todo = [t for t in tasks if t.run_id not in found]
        total, reused = len(tasks), len(found)
        if progress is not None:
            progress(reused, total, 0.0, math.nan if todo else 0.0)

        computed: dict[str, dict[str, Any]] = {}
        stats = {"startup_s": 0.0, "compute_s": 0.0, "workers": 0, "batch_size": 0,
                 "batches": 0}
        if todo:
            _compute(todo, folder, (manifest, recorded), computed, stats, workers=workers,
                     scheduler=scheduler, batch_size=batch_size, progress=progress,
                     done0=reused, total=total)

    rows = sorted([*found.values(), *computed.values()], key=lambda r: r["run_id"])
    run_s = sum((r["wall_s"] for r in computed.values()), 0.0)
    capacity = stats["compute_s"] * stats["workers"]
    return CampaignResult(
        rows=rows, runs=total, reused_runs=reused, batches=stats["batches"],
        reused_batches=len(on_disk), batch_size=stats["batch_size"], workers=stats["workers"],
        wall_s=time.perf_counter() - t_start, startup_s=stats["startup_s"],
        compute_s=stats["compute_s"], run_s=run_s,
        overhead_pct=100.0 * (capacity - run_s) / capacity if capacity > 0 else math.nan,
        out_dir=out_dir)


def _compute(todo: list[RunTask], folder: Path,
             listing: tuple[dict[str, list[str]], dict[str, Any] | None],
             computed: dict[str, dict[str, Any]], stats: dict[str, Any], *,
             workers: int | None, scheduler: str | None, batch_size: int | None,
             progress: ProgressCallback | None, done0: int, total: int) -> None:
    """Submit ``todo``'s batches and write each as it lands (fills ``computed``, ``stats``);
    ``listing`` is the manifest's batches (updated) and its study."""
    from distributed import as_completed

    manifest, recorded = listing
    t0 = time.perf_counter()
    store.warm_up()  # before the cluster: fails early without pyarrow
    with _client(workers, scheduler) as client:
        n_workers = sum(client.nthreads().values())
        stats["startup_s"] = time.perf_counter() - t0
        size = batch_size or choose_batch_size(
            len(todo), n_workers, sum(t.duration for t in todo) / len(todo))
        batches = {b.id: b for b in plan_batches(todo, size)}
        stats.update(workers=n_workers, batch_size=size)
        t_submit = time.perf_counter()
        pending = {}
        for b in batches.values():
            fut = client.submit(run_batch, list(b.tasks), key=f"batch-{b.id}", pure=False,
                                retries=2)
            pending[fut.key] = fut
        errors: list[BaseException] = []
        listed = time.perf_counter()  # the manifest's last write
        try:
            for fut in as_completed(list(pending.values())):
                b = batches[fut.key[len("batch-"):]]
                try:
                    rows = fut.result()
                    _check_rows(b, rows)
                except Exception as exc:  # raised after the other batches
                    exc.add_note(f"in batch {b.id} ({len(b.tasks)} runs); the campaign's "
                                 f"other batches are in {folder}: fix and resume")
                    errors.append(exc)
                    pending.pop(fut.key).release()
                    continue
                store.write_batch(folder, b.id, rows)
                pending.pop(fut.key).release()
                manifest[b.id] = list(b.run_ids)
                if time.perf_counter() - listed >= _MANIFEST_EVERY_S:
                    store.write_manifest(folder, manifest, recorded)
                    listed = time.perf_counter()
                computed.update((r["run_id"], r) for r in rows)
                stats["batches"] += 1
                stats["compute_s"] = time.perf_counter() - t_submit
                if progress is not None:
                    done = len(computed)
                    rate = done / stats["compute_s"]
                    left = len(todo) - done
                    progress(done0 + done, total, rate, left / rate if rate > 0 else math.nan)
        finally:
            if pending:  # interrupted, or a write failed: stop the rest at once
                with contextlib.suppress(Exception):
                    client.cancel(list(pending.values()), force=True)
            store.write_manifest(folder, manifest, recorded)  # every batch written is listed
        if errors:
            raise errors[0]
