"""The study engine: a study is a list of independent trials run in batches on an executor.

A :class:`Study` has ``n_trials`` trials with stable ids 0..n_trials-1. Trial ``i`` is a pure function of
the study's context (model parameters, protocol settings), of its own input (a grid cell, a parameter
sample: derived from ``i`` inside the batch function, so nothing large is shipped) and of its seed
``trial_seeds(seed, i)``. The trials are grouped into batches of ``batch_size`` consecutive ids: a batch
is the unit of work that goes to an executor and of storage (one Parquet file, :mod:`.store`).

``batch_size=None`` lets the engine choose it. In-process (:func:`pilot_batch_size`) a pilot grows the
first batch (1, 2, 4, ... trials) until it has cost :data:`TARGET_BATCH_CPU_S` of CPU time and sizes every
batch from that measured cost, so that the per-batch costs (a Parquet file, an fsync: ~1.5 ms of CPU) stay
near 1 % of the work. On Dask the study's ``batch_hint`` (or ``cost_s``) decides, without a pilot
(:func:`dask_batch_size`). The chosen size is stored in the manifest and in every partition file, and
``--resume`` adopts the stored one. Results do not depend on the batch size (every trial is a pure
function of its id: tests of batch-split independence).

Executors (:func:`run_study`):

- ``inprocess``: the batches one after another in this process (small studies, tests);
- ``local``: a ``distributed.LocalCluster`` of single-threaded worker processes (the default for a study
  whose estimated cost exceeds :data:`AUTO_LOCAL_CPU_S`);
- ``scheduler``: an existing Dask scheduler (``tcp://host:8786``): ``dask scheduler`` + ``dask worker``,
  dask-jobqueue (Slurm, PBS), dask-kubernetes.

Dask does the scheduling: one ``client.submit`` per batch, results collected with
``distributed.as_completed``; a killed worker's batches are rescheduled by the scheduler (a batch is
idempotent: it only returns its columns, the client writes them). Results are bit-identical for every
executor and number of workers: every trial is computed by the same code from the same inputs, the
result table is sorted by trial id, and no floating-point reduction runs across trials.
"""

import copy
import dataclasses
import hashlib
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from mike_ros.errors import UserError

AUTO_LOCAL_CPU_S = 20.0  # estimated CPU seconds above which "auto" starts a LocalCluster
# automatic batch size: a batch should cost at least this much CPU time. Per batch the client pays ~1-2 ms of
# CPU (a Parquet file, the manifest) and an fsync (~5 ms on this VM's disk): 0.25 s keeps that near 1 %
TARGET_BATCH_CPU_S = 0.25
MAX_AUTO_BATCH = 1 << 20  # trials: bounds the memory of one batch and what a kill can lose
EXECUTORS = ("auto", "inprocess", "local", "scheduler")


def trial_seeds(seed, ids):
    """Deterministic 64-bit seed per trial: SplitMix64 of (study seed, trial id), vectorised.

    Independent of the batch split and of the executor. Use as ``np.random.default_rng(seed_i)``."""
    ids = np.asarray(ids, dtype=np.uint64)
    with np.errstate(over="ignore"):
        z = ids * np.uint64(0x9E3779B97F4A7C15) + np.uint64(seed & 0xFFFFFFFFFFFFFFFF)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
    return z


@dataclass
class Study:
    """A study: ``trial_batch(context, ids, seeds) -> {column: 1-D array of len(ids)}``.

    ``trial_batch`` must be a module-level function (workers import it by name) and pure: the same ids
    give the same columns in any process. ``spec`` is a JSON-able description of everything the results
    depend on; its hash identifies the study in the store (``--resume`` refuses another study).
    ``cost_s`` is a rough CPU time per trial [s], used to choose the executor and for the first ETA.
    ``batch_size=None``: automatic (module docstring); ``batch_hint`` is then the size used on Dask."""

    name: str
    n_trials: int
    batch_size: object  # int, or None: automatic
    trial_batch: object
    context: object
    spec: dict
    seed: int = 0
    cost_s: float = 0.01
    code_version: str = field(default="")
    batch_hint: object = None

    def __post_init__(self):
        if self.n_trials < 1:
            raise UserError(f"study {self.name}: no trials")
        if self.batch_size is not None:
            self.batch_size = int(max(1, min(self.batch_size, self.n_trials)))
        if not self.code_version:
            from mike_ros import __version__

            self.code_version = __version__
        self.spec_hash = self.hash_for(self.batch_size)

    def hash_for(self, batch_size):
        """The study hash with this batch size. An automatic size (None) hashes as "auto": a resumed run
        then matches whatever size the killed run chose."""
        blob = json.dumps({"name": self.name, "n_trials": self.n_trials,
                           "batch_size": "auto" if batch_size is None else int(batch_size),
                           "seed": self.seed, "spec": self.spec, "code": self.code_version},
                          sort_keys=True, default=_json_default)
        return hashlib.sha256(blob.encode()).hexdigest()

    def with_batch_size(self, batch_size):
        """A copy with a fixed batch size and the same hash (the automatic choice of one run)."""
        out = copy.copy(self)
        out.batch_size = int(max(1, min(int(batch_size), self.n_trials)))
        return out

    @property
    def n_batches(self):
        if self.batch_size is None:
            raise ValueError(f"study {self.name}: the automatic batch size is not chosen yet")
        return -(-self.n_trials // self.batch_size)

    def batch_range(self, b):
        lo = b * self.batch_size
        return lo, min(lo + self.batch_size, self.n_trials)

    def batch_ids(self, b):
        return np.arange(*self.batch_range(b), dtype=np.int64)


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    raise TypeError(f"not JSON-able: {type(o).__name__}")


def execute_range(study, lo, hi):
    """Run trials lo..hi-1 -> (columns, info). Idempotent."""
    ids = np.arange(lo, hi, dtype=np.int64)
    seeds = trial_seeds(study.seed, ids)
    t0 = time.perf_counter()
    c0 = time.process_time()
    cols = study.trial_batch(study.context, ids, seeds)
    info = {"seconds": time.perf_counter() - t0, "cpu_seconds": time.process_time() - c0,
            "host": os.uname().nodename, "pid": os.getpid()}
    out = {"trial_id": ids, "seed": seeds}
    for k, v in cols.items():
        a = np.asarray(v)
        if a.shape != ids.shape:
            raise ValueError(f"study {study.name}: column {k!r} has shape {a.shape}, expected {ids.shape}")
        out[k] = a
    return out, info


def execute_batch(study, batch, run=0):
    """Run one batch (on a worker or in-process) -> (batch, columns, info). Idempotent."""
    out, info = execute_range(study, *study.batch_range(batch))
    return batch, out, info


def _concat_parts(parts):
    """Columns and info of consecutive ranges -> those of their union (per column np.concatenate: the
    same bytes as one call over the union, the trials being pure functions of their ids)."""
    cols = {k: np.concatenate([p[0][k] for p in parts]) for k in parts[0][0]}
    info = dict(parts[-1][1])
    info["seconds"] = sum(p[1]["seconds"] for p in parts)
    info["cpu_seconds"] = sum(p[1]["cpu_seconds"] for p in parts)
    return cols, info


def pilot_batch_size(study, target_cpu_s=None):
    """Measure the trial cost in-process on the first trials (1, 2, 4, ... until ``target_cpu_s`` of CPU
    time) -> (batch size, parts computed): the parts are trials 0..sum-1, the start of batch 0."""
    if target_cpu_s is None:
        target_cpu_s = TARGET_BATCH_CPU_S
    n = study.n_trials
    top = min(n, MAX_AUTO_BATCH)  # the pilot never computes more than batch 0 can hold
    parts, lo, k, cpu = [], 0, 1, 0.0
    while lo < top and cpu < target_cpu_s:
        hi = min(top, lo + k)
        parts.append(execute_range(study, lo, hi))
        cpu += parts[-1][1]["cpu_seconds"]
        lo = hi
        # double the chunk, but do not overshoot the target by more than the estimate's error
        need = (target_cpu_s - cpu) * lo / cpu if cpu > 0.0 else 2 * k
        k = int(max(1, min(2 * k, math.ceil(need))))
    size = n if cpu <= 0.0 else int(math.ceil(target_cpu_s * lo / cpu))
    return int(min(top, max(lo, size))), parts


def dask_batch_size(study):
    """Automatic batch size on Dask, without a pilot: the study's hint, else TARGET_BATCH_CPU_S / cost_s, at
    most 1/16 of the trials (enough batches to balance the workers)."""
    if study.batch_hint:
        return int(study.batch_hint)
    by_cost = TARGET_BATCH_CPU_S / max(study.cost_s, 1e-9)
    return int(max(1, min(MAX_AUTO_BATCH, -(-study.n_trials // 16), round(by_cost))))


def _probe():
    """What a worker runs before a study: it must import mike_ros (same version as the client)."""
    import numba

    from mike_ros import __version__

    return {"mike_ros": __version__, "numba": numba.__version__, "python": sys.version.split()[0]}


@dataclass
class StudyResult:
    table: object  # pyarrow.Table sorted by trial_id
    store: str
    run: int
    executor: str
    workers: int
    computed_batches: int
    resumed_batches: int
    seconds: float
    manifest: dict

    def column(self, name):
        return self.table.column(name).to_numpy()

    def summary(self):
        return {"store": self.store, "run": self.run, "executor": self.executor, "workers": self.workers,
                "trials": self.table.num_rows, "batches_computed": self.computed_batches,
                "batches_resumed": self.resumed_batches, "seconds": self.seconds}


def choose_executor(study, n_todo_trials, executor="auto", scheduler=None):
    if executor not in EXECUTORS:
        raise UserError(f"--executor {executor!r}: use one of {', '.join(EXECUTORS)}")
    if scheduler:
        if executor not in ("auto", "scheduler"):
            raise UserError(f"--scheduler {scheduler} and --executor {executor} contradict; drop one")
        return "scheduler"
    if executor == "scheduler":
        raise UserError("--executor scheduler needs --scheduler tcp://HOST:PORT")
    if executor == "auto":
        cpu = n_todo_trials * study.cost_s
        return "local" if (cpu > AUTO_LOCAL_CPU_S and (os.cpu_count() or 1) > 1) else "inprocess"
    return executor


def _progress(study, done_trials, quiet, desc):
    from tqdm import tqdm

    disable = quiet or not sys.stderr.isatty()
    return tqdm(total=study.n_trials, initial=done_trials, unit="trial", desc=desc or study.name, disable=disable,
                smoothing=0.05, dynamic_ncols=True, file=sys.stderr)


def run_study(study, out, executor="auto", scheduler=None, workers=None, resume=False, quiet=False, desc=None,
              on_batch=None):
    """Run ``study`` into the store directory ``out``; returns a :class:`StudyResult`.

    ``workers``: LocalCluster worker processes (default: the number of CPUs). ``on_batch(batch, info)`` is
    called after each batch has been written (tests use it to observe progress)."""
    from mike_ros.fsutil import ensure_dir
    from mike_ros.studies.store import Store, stored_batch_size, stored_explicit_batch_size

    t0 = time.perf_counter()
    pilot, size_from = None, "given"
    if study.batch_size is None:
        ensure_dir(out, "--out")  # a bad --out is refused before any trial runs
        size = stored_batch_size(out, study) if resume else None
        fixed = stored_explicit_batch_size(out, study) if (resume and size is None) else None
        if size is not None:
            study, size_from = study.with_batch_size(size), "stored (resume)"
        elif fixed is not None:  # a store of this study written with a fixed size (before the automatic one)
            study, size_from = dataclasses.replace(study, batch_size=fixed), "stored (resume, fixed-size store)"
        else:  # nothing stored: choose the size now (the pilot's trials start batch 0)
            kind = choose_executor(study, study.n_trials, executor, scheduler)
            if kind == "inprocess":
                (size, pilot), size_from = pilot_batch_size(study), "pilot"
            else:
                size, size_from = dask_batch_size(study), "hint"
            study = study.with_batch_size(size)
    store = Store(out, study)
    done = store.prepare(resume)
    todo = [b for b in range(study.n_batches) if b not in done]
    n_todo = sum(np.diff(study.batch_range(b))[0] for b in todo)
    kind = choose_executor(study, n_todo, executor, scheduler)
    n_workers = 1
    store.set_run_info(batch_size=study.batch_size, batch_size_from=size_from)
    bar = _progress(study, study.n_trials - n_todo, quiet, desc)
    try:
        if not todo:
            kind_used = "none (all batches stored)"
        elif kind == "inprocess":
            kind_used = "inprocess"
            store.set_run_info(executor=kind_used, workers=1, submitted=len(todo))
            for b in todo:
                lo, hi = study.batch_range(b)
                if pilot and b == 0:  # the pilot computed the first trials of batch 0
                    done_to = lo + sum(len(p[0]["trial_id"]) for p in pilot)
                    rest = [execute_range(study, done_to, hi)] if done_to < hi else []
                    cols, info = _concat_parts(pilot + rest)
                    pilot = None
                else:
                    cols, info = execute_range(study, lo, hi)
                store.write_batch(b, cols, info)
                bar.update(len(cols["trial_id"]))
                if on_batch:
                    on_batch(b, info)
        else:
            kind_used, n_workers = _run_dask(study, store, todo, kind, scheduler, workers, bar, on_batch)
    finally:
        bar.close()
        store.finish()
    table = store.table()
    if table.num_rows != study.n_trials or not np.array_equal(table.column("trial_id").to_numpy(),
                                                              np.arange(study.n_trials)):
        raise UserError(f"study {study.name}: the store {store.path} holds {table.num_rows} of {study.n_trials} trials")
    return StudyResult(table=table, store=store.path, run=store.run, executor=kind_used, workers=n_workers,
                       computed_batches=len(todo), resumed_batches=len(done), seconds=time.perf_counter() - t0,
                       manifest=store.manifest)


def _run_dask(study, store, todo, kind, scheduler, workers, bar, on_batch):
    import logging

    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if kind == "local":
        n = int(workers or (os.cpu_count() or 1))
        if n < 1:
            raise UserError(f"--workers {workers}: need at least 1")
        # one thread per worker process: the trials are CPU-bound Python/numba code (the GIL); Dask's nanny
        # already pins OMP/MKL/OpenBLAS to one thread per worker
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                               silence_logs=logging.CRITICAL)
        client = Client(cluster)
        label = f"local ({n} workers)"
    else:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise UserError(f"--scheduler {scheduler}: cannot reach a Dask scheduler ({exc})") from None
        label = f"scheduler {scheduler}"
    try:
        try:
            probes = client.run(_probe)
        except Exception as exc:  # noqa: BLE001 - any failure here means the workers cannot run mike_ros
            raise UserError(f"the Dask workers cannot run mike_ros ({type(exc).__name__}: {exc}); install the same "
                            "mike_ros on every worker (pip install .) or start them with PYTHONPATH=<this repo>") from None
        bad = {w: p["mike_ros"] for w, p in probes.items() if p["mike_ros"] != study.code_version}
        if bad:
            raise UserError(f"Dask workers run another mike_ros version ({bad}) than this client "
                            f"({study.code_version}): results would mix code versions; update them")
        n_workers = len(probes)
        store.set_run_info(executor=label, workers=n_workers, submitted=len(todo))
        futures = [client.submit(execute_batch, study, b, store.run, pure=False,
                                 key=f"{study.name}-{study.spec_hash[:10]}-r{store.run}-b{b:06d}")
                   for b in todo]
        for fut in as_completed(futures):
            b, cols, info = fut.result()
            store.write_batch(b, cols, info)
            bar.update(len(cols["trial_id"]))
            fut.release()
            if on_batch:
                on_batch(b, info)
        return label, n_workers
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def add_engine_args(p, default_out=None):
    """The executor options shared by every study command."""
    g = p.add_argument_group("study engine (Dask)")
    g.add_argument("--executor", choices=EXECUTORS, default="auto",
                   help="auto (default): in-process for small studies, else a LocalCluster; or an existing "
                        "scheduler with --scheduler")
    g.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, e.g. tcp://host:8786")
    g.add_argument("--workers", type=int, default=None, help="LocalCluster worker processes (default: CPUs)")
    g.add_argument("--out", metavar="DIR", default=default_out,
                   help="result store directory (Parquet partitions + _manifest.json)")
    g.add_argument("--resume", action="store_true",
                   help="continue a killed study in --out, recomputing no stored trial")
    g.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    return g


def engine_kwargs(args):
    """The run_study keywords of the parsed engine options, checked (call it before any work)."""
    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers {args.workers}: need at least 1")
    if args.executor == "scheduler" and not args.scheduler:
        raise UserError("--executor scheduler needs --scheduler tcp://HOST:PORT")
    if args.scheduler and args.executor not in (None, "auto", "scheduler"):
        raise UserError(f"--scheduler {args.scheduler} and --executor {args.executor} contradict; drop one")
    return dict(executor=args.executor, scheduler=args.scheduler, workers=args.workers, resume=args.resume,
                quiet=args.quiet)


def tables_identical(a, b, ignore=("_run",)):
    """True when two result tables hold the same columns with the same bytes (NaN == NaN, -0.0 != 0.0)."""
    ca = [c for c in a.column_names if c not in ignore]
    cb = [c for c in b.column_names if c not in ignore]
    if ca != cb or a.num_rows != b.num_rows:
        return False
    for c in ca:
        x, y = a.column(c).to_numpy(), b.column(c).to_numpy()
        if x.dtype != y.dtype:
            return False
        if x.dtype == object:
            if list(x) != list(y):
                return False
        elif np.ascontiguousarray(x).tobytes() != np.ascontiguousarray(y).tobytes():
            return False
    return True


def default_out(name, study):
    return os.path.join("runs", "studies", f"{name}-{study.spec_hash[:12]}")
