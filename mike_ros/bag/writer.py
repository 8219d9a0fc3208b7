"""rosbag2-compatible MCAP writer on top of ``mcap.writer.Writer``.

What a file holds (see ``ROS_NOTES.md``): header profile ``ros2``; one Schema per type (``ros2msg``, the
full definition); one Channel per topic (``cdr``, ``offered_qos_profiles`` YAML, ``topic_type_hash``);
Messages whose data is the raw CDR (with its 4-byte encapsulation header), ``log_time`` = receive
time, ``publish_time`` = send time; chunks with message indexes; summary with statistics and chunk
indexes; and, as rosbag2_storage_mcap does at close, a Metadata record ``rosbag2`` whose
``serialized_metadata`` is the bag's rosbag2 metadata (the ``metadata.yaml`` map below, with
``ros_distro``), so ``ros2 bag info FILE.mcap`` shows the distro.

Crash safety: the file is written through an unbuffered descriptor and a chunk is closed (compressed
and handed to the kernel) when it reaches ``chunk_size`` bytes, ``chunk_max_messages`` messages, or
spans ``chunk_interval_s`` of log time or of wall time. A SIGKILL therefore loses only the open chunk;
:class:`mike_ros.bag.BagReader` reads such a file up to its last complete chunk. Schemas and channels
are also written outside chunks when a topic is added, so a damaged chunk never hides a topic's
definition from the chunks after it. Any ``OSError`` (disk full, file size limit, ...) becomes a one-line
:class:`~mike_ros.errors.UserError`; everything before the failed chunk stays readable.

Splitting (``split_size_bytes`` / ``split_duration_s``) uses rosbag2's directory layout: the bag is the
directory ``<base>/`` (``<base>`` = ``path`` without ``.mcap``) holding ``<name>_0.mcap``,
``<name>_1.mcap``, ... (``<name>`` = the last part of ``<base>``), each complete in itself with all schemas
and channels, and ``metadata.yaml`` (rosbag2 Jazzy, version 9: see rosbag2_storage's ``yaml.hpp``),
rewritten after every closed file so a crash leaves it listing the files finished so far. ``ros2 bag
info <base>`` and ``rosbags`` read the directory.

The ROS distro recorded is ``$ROS_DISTRO``, else ``jazzy`` (the distro these interfaces are built for).
"""

import errno
import functools
import os
import threading
import time

import yaml

import mcap
from mcap.data_stream import RecordBuilder
from mcap.records import Channel, Schema
from mcap.writer import CompressionType, Writer

from mike_ros._version import __version__
from mike_ros.bag.qos import as_profiles, dump_offered_qos_profiles
from mike_ros.bag.schema import DefinitionLibrary, normalize_type_name
from mike_ros.errors import UserError

try:
    _MCAP_VERSION = mcap.__version__
except AttributeError:  # pragma: no cover
    from mcap.writer import __version__ as _MCAP_VERSION

LIBRARY = f"mike_ros/{__version__} (mcap-python/{_MCAP_VERSION})"
PROFILE = "ros2"
_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                None: CompressionType.NONE, "none": CompressionType.NONE,
                "": CompressionType.NONE}
_MSG_OVERHEAD = 9 + 2 + 4 + 8 + 8  # record prefix + channel id, sequence, log/publish time


class _Sink:
    """Unbuffered file output that counts bytes (``mcap`` asks for ``tell()``)."""

    def __init__(self, path):
        self.path = path
        self.count = 0
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)

    def write(self, data):
        view = memoryview(data)
        while view.nbytes:
            n = os.write(self._fd, view)
            if n <= 0:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            self.count += n
            view = view[n:]
        return len(data)

    def tell(self):
        return self.count

    def flush(self):
        pass

    def fsync(self):
        os.fsync(self._fd)

    def close(self):
        if self._fd is not None:
            fd, self._fd = self._fd, None
            os.close(fd)


class _Topic:
    __slots__ = ("name", "type", "definition", "encoding", "metadata", "count", "channel_id",
                 "sequence")

    def __init__(self, name, type_name, definition, metadata):
        self.name = name
        self.type = type_name
        self.definition = definition
        self.encoding = "ros2msg"
        self.metadata = metadata
        self.count = 0
        self.channel_id = None
        self.sequence = 0


def _locked(method):
    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        with self._lock:
            return method(self, *args, **kwargs)
    return wrapper


ROS_DISTRO = os.environ.get("ROS_DISTRO") or "jazzy"
METADATA_VERSION = 9  # rosbag2 Jazzy (rosbag2_storage/bag_metadata.hpp)


# libyaml's emitter where PyYAML was built with it: the metadata is dumped again at every split (into the
# file's rosbag2 record and metadata.yaml) and lists every file so far; the pure-Python emitter took 0.2 s a
# dump at 900 files (a 69 kB bag split at 8 kB: 115 s of test time)
_YAML_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


def _dump_yaml(data, stream=None):
    return yaml.dump(data, stream, Dumper=_YAML_DUMPER, sort_keys=False)


def bag_directory(path):
    """The rosbag2 bag directory of a split bag ``path``: ``path`` without ``.mcap``."""
    return path[:-5] if path.endswith(".mcap") else path


def split_path(path, index):
    """Path of split file ``index`` of the bag ``path``: ``<base>/<name>_<index>.mcap``."""
    base = bag_directory(path)
    return os.path.join(base, f"{os.path.basename(base)}_{index}.mcap")


def existing_output(path, split):
    """What already exists where a bag ``path`` would be written (None if nothing): the file, or for a
    split bag its directory (rosbag2 refuses an existing bag directory too)."""
    target = bag_directory(path) if split else path
    return target if os.path.lexists(target) else None


def _ns(value):
    return {"nanoseconds": int(value)}


def _since_epoch(value):
    return {"nanoseconds_since_epoch": int(value)}


class BagWriter:
    """Write a rosbag2-compatible MCAP bag.

    ``path``: output file (``.mcap``); with splitting, the files are ``<base>_<n>.mcap``.
    ``compression``: ``"zstd"`` (default), ``"lz4"`` or ``None``.
    ``chunk_size``: uncompressed bytes per chunk (default 1 MiB); ``chunk_max_messages``,
    ``chunk_interval_s``: other chunk bounds (see the module docstring).
    ``library``: a :class:`~mike_ros.bag.schema.DefinitionLibrary` to look up ``.msg`` files.
    ``fsync``: fsync each file when it is closed.
    """

    def __init__(self, path, compression="zstd", chunk_size=1024 * 1024, split_size_bytes=None,
                 split_duration_s=None, chunk_max_messages=10000, chunk_interval_s=1.0,
                 library=None, fsync=True):
        path = os.fspath(path)
        if compression not in _COMPRESSION:
            raise UserError(f"unknown bag compression {compression!r}: use zstd, lz4 or none")
        if split_size_bytes is not None and split_size_bytes < 1024:
            raise UserError(f"split size {split_size_bytes} B is too small: use at least 1024 B")
        if split_duration_s is not None and split_duration_s <= 0:
            raise UserError(f"split duration {split_duration_s} s must be positive")
        if chunk_size <= 0 or chunk_max_messages <= 0 or chunk_interval_s <= 0:
            raise UserError("chunk size, message count and interval must be positive")
        self.path = path
        self.compression = compression if compression not in ("none", "") else None
        self.chunk_size = int(chunk_size)
        self.chunk_max_messages = int(chunk_max_messages)
        self.chunk_interval_ns = int(chunk_interval_s * 1e9)
        self.split_size_bytes = split_size_bytes
        self.split_duration_ns = None if split_duration_s is None else int(split_duration_s * 1e9)
        self.library = library or DefinitionLibrary()
        self.fsync = fsync
        self.paths = []
        self.directory = bag_directory(path) if self._splitting() else None
        self._files = []  # per closed or open file: [path, first log ns, last log ns, messages]
        self._lock = threading.RLock()
        self._topics = {}
        self._sink = None
        self._writer = None
        self._error = None
        self._closed = False
        self.message_count = 0
        self.chunks_written = 0
        self._bytes_closed_files = 0
        self._open_next()

    # -- public API -------------------------------------------------------------------------
    @property
    def counts(self):
        """Messages written per topic (all files)."""
        return {t.name: t.count for t in self._topics.values()}

    @property
    def topics(self):
        """``{topic: type}`` of the added topics."""
        return {t.name: t.type for t in self._topics.values()}

    @property
    def bytes_written(self):
        """Bytes handed to the OS so far (all files; the open chunk is not included)."""
        return self._bytes_closed_files + (self._sink.count if self._sink else 0)

    @_locked
    def add_topic(self, name, type_name, qos=None, definition=None, type_hash=None):
        """Declare a topic. ``type_name``: ``pkg/msg/Type``; ``qos``: offered profile(s) (see
        :func:`~mike_ros.bag.qos.as_profiles`); ``definition``: full schema text to use instead of
        the ``.msg`` lookup. Adding a known topic again with the same type is a no-op."""
        self._check_usable()
        type_name = normalize_type_name(type_name)
        if name in self._topics:
            if self._topics[name].type != type_name:
                raise UserError(f"topic {name} already recorded as {self._topics[name].type}, "
                                f"cannot add it again as {type_name}")
            return
        if not name or not name.startswith("/"):
            raise UserError(f"bad topic name {name!r}: must start with '/'")
        if definition is None:
            definition = self.library.full_text(type_name)
        if type_hash is None:
            type_hash = self.library.type_hash(type_name)
        metadata = {"offered_qos_profiles": dump_offered_qos_profiles(as_profiles(qos)),
                    "topic_type_hash": type_hash or ""}
        topic = _Topic(name, type_name, definition, metadata)
        self._topics[name] = topic
        self._guard(self._declare, topic)

    @_locked
    def write(self, topic, data, log_time_ns, publish_time_ns=None):
        """Append one message: ``data`` = serialized CDR bytes (as ``serialize_message`` returns)."""
        self._check_usable()
        t = self._topics.get(topic)
        if t is None:
            raise UserError(f"topic {topic} was not added to the bag before writing to it")
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise UserError(f"message data for {topic} must be serialized bytes, "
                            f"got {type(data).__name__}")
        log_time_ns = int(log_time_ns)
        publish_time_ns = log_time_ns if publish_time_ns is None else int(publish_time_ns)
        if log_time_ns < 0 or publish_time_ns < 0:
            raise UserError(f"negative timestamp on {topic}: log {log_time_ns}, "
                            f"publish {publish_time_ns}")
        if self._file_messages and self._should_split(log_time_ns):
            self._guard(self._rotate)
        t.sequence += 1
        self._guard(self._writer.add_message, t.channel_id, log_time_ns, data, publish_time_ns,
                    t.sequence)
        t.count += 1
        self.message_count += 1
        self._file_messages += 1
        if self._file_first_ns is None:
            self._file_first_ns = log_time_ns
        f = self._files[-1]
        f[1] = log_time_ns if f[1] is None else min(f[1], log_time_ns)
        f[2] = log_time_ns if f[2] is None else max(f[2], log_time_ns)
        f[3] += 1
        if self._chunk_messages == 0:
            self._chunk_first_ns = log_time_ns
            self._chunk_wall = time.monotonic()
        self._chunk_messages += 1
        self._chunk_bytes += len(data) + _MSG_OVERHEAD
        if (self._chunk_bytes >= self.chunk_size
                or self._chunk_messages >= self.chunk_max_messages
                or abs(log_time_ns - self._chunk_first_ns) >= self.chunk_interval_ns):
            self.flush()
        elif self._chunk_messages % 64 == 0:
            self.maybe_flush()

    @_locked
    def maybe_flush(self):
        """Close the open chunk if it is older than ``chunk_interval_s`` of wall time (call this
        from a timer so a quiet topic still reaches the disk)."""
        if (self._chunk_messages and not self._error and not self._closed
                and time.monotonic() - self._chunk_wall >= self.chunk_interval_ns * 1e-9):
            self.flush()

    @_locked
    def flush(self):
        """Close the open chunk (if any) and hand it to the OS."""
        self._check_usable()
        if self._chunk_messages:
            self._guard(self._writer.flush)
            self.chunks_written += 1
            self._chunk_messages = 0
            self._chunk_bytes = 0

    @_locked
    def close(self):
        """Finish the file(s): last chunk, message indexes, summary with statistics, footer.
        After a write error only the descriptor is closed (the file stays readable up to the last
        complete chunk). Safe to call twice."""
        if self._closed:
            return
        self._closed = True
        try:
            if self._error is None:
                self._guard(self._finish_file)
        finally:
            if self._sink is not None:
                self._sink.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            if not self._closed and self._sink is not None:
                self._sink.close()
        except Exception:
            pass

    def metadata(self):
        """The bag's rosbag2 metadata (the map under ``rosbag2_bagfile_information`` in
        ``metadata.yaml``, Jazzy version 9), for the files written so far."""
        files = [dict(path=os.path.basename(p), starting_time=_since_epoch(lo or 0),
                      duration=_ns((hi or 0) - (lo or 0)), message_count=n) for p, lo, hi, n in self._files]
        firsts = [f[1] for f in self._files if f[1] is not None]
        lasts = [f[2] for f in self._files if f[2] is not None]
        start = min(firsts) if firsts else 0
        topics = [dict(topic_metadata=dict(
                           name=t.name, type=t.type, serialization_format="cdr",
                           offered_qos_profiles=yaml.safe_load(t.metadata["offered_qos_profiles"]) or [],
                           type_description_hash=t.metadata["topic_type_hash"]),
                       message_count=t.count) for t in self._topics.values()]
        return dict(version=METADATA_VERSION, storage_identifier="mcap", duration=_ns(max(lasts) - start if lasts else 0),
                    starting_time=_since_epoch(start), message_count=self.message_count,
                    topics_with_message_count=topics,
                    # chunk compression is the MCAP storage's own; rosbag2_compression is not used
                    compression_format="", compression_mode="",
                    relative_file_paths=[f["path"] for f in files], files=files, custom_data={},
                    ros_distro=ROS_DISTRO)

    def _write_metadata_yaml(self):
        if self.directory is None:
            return
        target = os.path.join(self.directory, "metadata.yaml")
        tmp = target + ".tmp"
        with open(tmp, "w", encoding="utf-8") as f:
            _dump_yaml({"rosbag2_bagfile_information": self.metadata()}, f)
        os.replace(tmp, target)

    def remove_files(self):
        """Delete what this (closed) bag wrote: its files, ``metadata.yaml``, an emptied bag directory."""
        extra = [os.path.join(self.directory, "metadata.yaml")] if self.directory else []
        for p in self.paths + extra:
            try:
                os.remove(p)
            except OSError:
                pass
        if self.directory:
            try:
                os.rmdir(self.directory)
            except OSError:
                pass

    # -- internals --------------------------------------------------------------------------
    def _splitting(self):
        return self.split_size_bytes is not None or self.split_duration_ns is not None

    def _check_usable(self):
        if self._closed:
            raise UserError(f"bag {self.path} is already closed")
        if self._error is not None:
            raise UserError(self._error)

    def _guard(self, func, *args):
        try:
            return func(*args)
        except OSError as e:
            path = self._sink.path if self._sink else self.path
            why = e.strerror or str(e)
            if e.errno in (errno.ENOSPC, errno.EFBIG, errno.EDQUOT):
                why += " (disk full or file size limit)"
            self._error = (f"cannot write bag {path}: {why}; {self._readable_hint()}")
            raise UserError(self._error) from None

    def _readable_hint(self):
        return (f"at least {self.message_count - self._chunk_messages} of the "
                f"{self.message_count} messages written stay readable (up to the last complete "
                f"chunk)")

    def _open_next(self):
        index = len(self.paths)
        path = split_path(self.path, index) if self._splitting() else self.path
        directory = os.path.dirname(os.path.abspath(path))
        try:
            os.makedirs(directory, exist_ok=True)
            self._sink = _Sink(path)
        except OSError as e:
            raise UserError(f"cannot create bag file {path}: {e.strerror or e}") from None
        self.paths.append(path)
        self._files.append([path, None, None, 0])
        self._writer = Writer(self._sink, chunk_size=2**62,
                              compression=_COMPRESSION[self.compression])
        self._schema_ids = {}
        self._channels_in_file = 0
        self._file_messages = 0
        self._file_first_ns = None
        self._chunk_messages = 0
        self._chunk_bytes = 0
        self._chunk_first_ns = 0
        self._chunk_wall = time.monotonic()
        self._guard(self._writer.start, PROFILE, LIBRARY)
        for topic in self._topics.values():
            self._guard(self._declare, topic)

    def _declare(self, topic):
        """Register schema/channel; also write them outside any chunk first (crash safety)."""
        if self._chunk_messages:
            self._writer.flush()
            self.chunks_written += 1
            self._chunk_messages = 0
            self._chunk_bytes = 0
        rb = RecordBuilder()
        new_schema = topic.type not in self._schema_ids
        if new_schema:
            schema_id = len(self._schema_ids) + 1
            Schema(id=schema_id, name=topic.type, encoding=topic.encoding,
                   data=topic.definition.encode("utf-8")).write(rb)
        else:
            schema_id = self._schema_ids[topic.type]
        # mcap.Writer numbers channels 1, 2, ... in registration order.
        channel_id = self._channels_in_file + 1
        Channel(id=channel_id, topic=topic.name, message_encoding="cdr", schema_id=schema_id,
                metadata=topic.metadata).write(rb)
        self._sink.write(rb.end())
        if new_schema:
            got = self._writer.register_schema(topic.type, topic.encoding,
                                               topic.definition.encode("utf-8"))
            assert got == schema_id
            self._schema_ids[topic.type] = schema_id
        got = self._writer.register_channel(topic.name, "cdr", schema_id, topic.metadata)
        assert got == channel_id
        topic.channel_id = channel_id
        self._channels_in_file = channel_id

    def _should_split(self, log_time_ns):
        if self.split_size_bytes is not None:
            if self._sink.count + self._chunk_bytes >= self.split_size_bytes:
                return True
        if self.split_duration_ns is not None and self._file_first_ns is not None:
            if log_time_ns - self._file_first_ns >= self.split_duration_ns:
                return True
        return False

    def _finish_file(self):
        if self._chunk_messages:
            self.chunks_written += 1
            self._chunk_messages = 0
            self._chunk_bytes = 0
        self._writer.add_metadata("rosbag2", {"serialized_metadata": _dump_yaml(self.metadata())})
        self._writer.finish()
        if self.fsync:
            try:
                self._sink.fsync()
            except OSError:
                pass
        self._write_metadata_yaml()

    def _rotate(self):
        self._finish_file()
        self._bytes_closed_files += self._sink.count
        self._sink.close()
        self._sink = None
        self._open_next()
