"""Columnar result store of a study: one Parquet file per completed batch plus a manifest.

Layout of a store directory::

    _manifest.json          what the study is (spec, hash), its runs, the completed batches
    part-000000.parquet     the rows of batch 0 (trial_id, seed, the study's columns, _run)
    part-000001.parquet     ...

``pyarrow.parquet.read_table(DIR)`` (or ``pandas.read_parquet(DIR)``) reads all the partitions: files whose
names start with ``_`` or ``.`` (the manifest, temporaries) are skipped by Arrow's dataset discovery.
Rows are sorted by ``trial_id`` only in :meth:`Store.table`; the files follow the order of completion.

Crash safety: a partition is written to a temporary file, fsynced and renamed, so a file that exists is
complete and its bytes are on disk before its name appears (the rename itself is made durable by the
directory fsync at the end of the run; before that, an OS crash can at worst lose the name of a batch,
which a resumed run then recomputes, never a half-written file).
The partition files are the truth: each carries the study hash, its batch number and the run that wrote
it in its Parquet key-value metadata, and a resumed run adopts every matching file, even one written
just before a crash that the manifest had not recorded yet. ``_run`` (per row) and the manifest's
``runs`` list show which invocation computed each trial.
"""

import datetime
import glob
import json
import os
import time

import numpy as np

from mike_ros.errors import UserError

MANIFEST = "_manifest.json"
FORMAT = "mike_ros.study/1"
META_HASH = b"mike_ros.study_hash"
META_BATCH = b"mike_ros.batch"
META_RUN = b"mike_ros.run"
META_BATCH_SIZE = b"mike_ros.batch_size"


def _now():
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def part_name(batch):
    return f"part-{batch:06d}.parquet"


def _atomic_write_bytes(path, data):
    tmp = os.path.join(os.path.dirname(path), "." + os.path.basename(path) + f".{os.getpid()}.tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _fsync_dir(path):
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass  # some file systems cannot fsync a directory
    finally:
        os.close(fd)


def _partition_files(path):
    return sorted(glob.glob(os.path.join(path, "part-*.parquet")))


def stored_batch_size(path, study):
    """The batch size of the partitions of ``study`` already in ``path`` (None if there are none).

    A study with an automatic batch size resumes with the size its first run chose."""
    import pyarrow.parquet as pq

    for f in _partition_files(path):
        try:
            md = pq.read_schema(f).metadata or {}
        except Exception:  # noqa: BLE001 - unreadable: Store._scan removes it
            continue
        if md.get(META_HASH, b"").decode() == study.spec_hash and META_BATCH_SIZE in md:
            return int(md[META_BATCH_SIZE])
    return None


def stored_explicit_batch_size(path, study):
    """For a study with an automatic batch size: the size of a store of the same study written with a fixed
    size (a ``--batch-size``, or the engine before the automatic size), i.e. the size B whose hash
    ``study.hash_for(B)`` the store carries; None if there is no such store. Candidates for B: the
    manifest's ``batch_size`` and each partition's row count (every batch but the last is full)."""
    import pyarrow.parquet as pq

    hashes, sizes = set(), set()
    try:
        with open(os.path.join(path, MANIFEST)) as f:
            m = json.load(f)
        hashes.add(m.get("spec_hash"))
        sizes.add(int(m["batch_size"]))
    except (OSError, ValueError, KeyError, TypeError):
        pass  # a missing or damaged manifest: the partition files below
    for f in _partition_files(path):
        try:
            meta = pq.read_metadata(f)
        except Exception:  # noqa: BLE001 - unreadable: Store._scan removes it
            continue
        hashes.add((meta.metadata or {}).get(META_HASH, b"").decode())
        sizes.add(int(meta.num_rows))
    for b in sorted(sizes):
        if b >= 1 and study.hash_for(b) in hashes:
            return b
    return None


class Store:
    """The Parquet store of one study in directory ``path``."""

    def __init__(self, path, study):
        self.path = os.path.abspath(path)
        self.study = study
        self.manifest = None
        self.run = 0
        self._last_manifest_write = 0.0
        self._written = {}  # batch -> the table this run wrote (table() reads only the earlier runs' files)

    # ------------------------------------------------------------------------------------------
    def prepare(self, resume):
        """Create or reopen the store; returns the set of completed batch numbers.

        ``resume``: keep every partition of this study already written (a different study in the same
        directory is an error). Otherwise the study starts over: its earlier partitions are removed."""
        st = self.study
        from mike_ros.fsutil import ensure_dir

        ensure_dir(self.path, "--out")
        mpath = os.path.join(self.path, MANIFEST)
        old = None
        if os.path.exists(mpath):
            try:
                with open(mpath) as f:
                    old = json.load(f)
            except (OSError, ValueError):
                old = None  # a damaged manifest: the partition files below still tell what is done
        for tmp in glob.glob(os.path.join(self.path, ".part-*.tmp")):
            os.remove(tmp)
        done = {}
        if resume:
            if old is not None and old.get("spec_hash") not in (None, st.spec_hash):
                raise UserError(f"--resume: the store {self.path} holds another study ({old.get('study')}, "
                                f"hash {old.get('spec_hash', '?')[:12]}, this one {st.spec_hash[:12]}); give the "
                                "same arguments as the killed run or a new --out")
            done = self._scan()
        else:
            for f in glob.glob(os.path.join(self.path, "part-*.parquet")):
                os.remove(f)
        runs = list(old.get("runs", [])) if (resume and old) else []
        self.run = 1 + max([r.get("run", 0) for r in runs] + [max(done.values(), default=0)])
        runs.append({"run": self.run, "started": _now(), "finished": None, "executor": None,
                     "batches_before": len(done), "submitted": 0, "completed": 0})
        batches = {}
        if resume and old:
            batches = {b: v for b, v in old.get("batches", {}).items() if int(b) in done}
        for b, run in done.items():
            batches.setdefault(str(b), {"file": part_name(b), "trials": list(st.batch_range(b)), "run": run,
                                        "adopted_from_file": True})
        self.manifest = {
            "format": FORMAT, "study": st.name, "spec_hash": st.spec_hash, "spec": st.spec,
            "n_trials": st.n_trials, "batch_size": st.batch_size, "n_batches": st.n_batches, "seed": st.seed,
            "columns": None, "mike_ros_version": st.code_version, "runs": runs, "batches": batches,
            "complete": len(done) == st.n_batches,
        }
        if old and old.get("columns"):
            self.manifest["columns"] = old["columns"]
        self.write_manifest(force=True)
        return set(done)

    def _scan(self):
        """Completed batches found on disk: {batch: run} of partition files of this study."""
        import pyarrow.parquet as pq

        done = {}
        for f in _partition_files(self.path):
            try:
                md = pq.read_schema(f).metadata or {}
            except Exception:  # noqa: BLE001 - an unreadable file is not a completed batch
                os.remove(f)
                continue
            if md.get(META_HASH, b"").decode() != self.study.spec_hash:
                raise UserError(f"--resume: {f} belongs to another study; give the same arguments as the killed "
                                "run or a new --out")
            b = int(md[META_BATCH])
            if META_BATCH_SIZE in md and int(md[META_BATCH_SIZE]) != self.study.batch_size:
                raise UserError(f"--resume: {f} holds batches of {int(md[META_BATCH_SIZE])} trials, this run "
                                f"{self.study.batch_size}; give the same --batch-size as the killed run")
            if 0 <= b < self.study.n_batches and os.path.basename(f) == part_name(b):
                done[b] = int(md.get(META_RUN, b"0"))
        return done

    # ------------------------------------------------------------------------------------------
    def set_run_info(self, **info):
        self.manifest["runs"][-1].update(info)

    def write_batch(self, batch, columns, info):
        """Write the rows of ``batch`` (dict name -> 1-D array, including trial_id and seed)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        cols = dict(columns)
        n = len(cols["trial_id"])
        cols["_run"] = np.full(n, self.run, dtype=np.int32)
        table = pa.table(cols)
        self._written[batch] = table
        table = table.replace_schema_metadata({META_HASH: self.study.spec_hash.encode(),
                                               META_BATCH: str(batch).encode(), META_RUN: str(self.run).encode(),
                                               META_BATCH_SIZE: str(self.study.batch_size).encode()})
        path = os.path.join(self.path, part_name(batch))
        sink = pa.BufferOutputStream()
        pq.write_table(table, sink, compression="zstd")
        _atomic_write_bytes(path, memoryview(sink.getvalue()))
        m = self.manifest
        if m["columns"] is None:
            m["columns"] = {f.name: str(f.type) for f in table.schema}
        m["batches"][str(batch)] = {"file": part_name(batch), "trials": list(self.study.batch_range(batch)),
                                    "run": self.run, **info}
        m["runs"][-1]["completed"] += 1
        self.write_manifest()

    def write_manifest(self, force=False):
        """Rewrite the manifest (at most once a second unless ``force``: the files are the truth)."""
        now = time.monotonic()
        if not force and now - self._last_manifest_write < 1.0:
            return
        m = self.manifest
        m["complete"] = len(m["batches"]) == m["n_batches"]
        m["batches"] = dict(sorted(m["batches"].items(), key=lambda kv: int(kv[0])))
        _atomic_write_bytes(os.path.join(self.path, MANIFEST), json.dumps(m, indent=1).encode())
        self._last_manifest_write = now

    def finish(self):
        self.manifest["runs"][-1]["finished"] = _now()
        self.write_manifest(force=True)
        _fsync_dir(self.path)  # the renames of this run's partitions and manifest are durable from here

    # ------------------------------------------------------------------------------------------
    def table(self, columns=None):
        """All rows of the study as one ``pyarrow.Table`` sorted by trial_id (without schema metadata).

        The batches this run wrote come from memory (the same table that went into their file: a Parquet
        round trip keeps every value and type, test_studies_engine checks it); only the earlier runs'
        partitions are read, in one dataset scan."""
        import pyarrow as pa

        mine = [t.select(columns) if columns else t for t in self._written.values()]
        others = [f for f in _partition_files(self.path)
                  if int(os.path.basename(f)[5:-8]) not in self._written]
        if others:
            mine.append(_read_files(others, columns))
        if not mine:
            raise UserError(f"{self.path}: no study results (part-*.parquet) found")
        return pa.concat_tables(mine).replace_schema_metadata(None).sort_by("trial_id")


def _read_files(files, columns=None):
    """Parquet files -> one table, in one pyarrow.dataset scan (threaded), without schema metadata."""
    import pyarrow.dataset as ds

    return ds.dataset(files, format="parquet").to_table(columns=columns).replace_schema_metadata(None)


def read_table(path, columns=None):
    """Read a study directory into one ``pyarrow.Table`` sorted by ``trial_id``."""
    files = _partition_files(path)
    if not files:
        raise UserError(f"{path}: no study results (part-*.parquet) found")
    return _read_files(files, columns).sort_by("trial_id")


def read_manifest(path):
    try:
        with open(os.path.join(path, MANIFEST)) as f:
            return json.load(f)
    except (OSError, ValueError) as exc:
        raise UserError(f"{path}: cannot read {MANIFEST} ({exc})") from None
