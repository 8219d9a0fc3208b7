"""Tolerant reader for rosbag2 MCAP bags (ours, ``ros2 bag record -s mcap``, or any ``ros2`` MCAP).

A healthy file is read through its summary (``mcap`` parses footer and summary; chunk indexes give
time ranges, so a time window or topic filter skips chunks). A file without a usable summary -- the
recorder was killed, the disk filled up, the copy was cut short -- is scanned record by record up to
the last complete record; a chunk that fails to decompress or whose CRC does not match is skipped.
Each such loss becomes a warning (:class:`BagWarning`, also listed in :attr:`BagReader.warnings`),
never an exception. A file that is not MCAP at all, or is empty, is a one-line
:class:`~mike_ros.errors.UserError`.

Messages come out in log-time order (ties: file order), across all files of a split bag.
"""

import glob
import heapq
import mmap
import os
import re
import struct
import warnings
import zlib
from dataclasses import dataclass, field
from datetime import datetime, timezone
from typing import List, NamedTuple, Optional

from mike_ros.bag.qos import parse_offered_qos_profiles
from mike_ros.errors import UserError

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 1, 2, 3, 4, 5, 6
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_STATISTICS, OP_DATA_END = 7, 8, 0x0B, 0x0F
MAX_OPCODE = 0x0F
_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_PREFIX = struct.Struct("<BQ")
_MSG_HEAD = struct.Struct("<HIQQ")
_CHUNK_HEAD = struct.Struct("<QQQI")
_FOOTER = struct.Struct("<BQQQI")
FOOTER_SIZE = _FOOTER.size


class BagWarning(UserWarning):
    """Something in a bag was unreadable and skipped; the text says what was lost."""


class BagMessage(NamedTuple):
    topic: str
    type: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int
    sequence: int = 0


@dataclass
class TopicInfo:
    name: str
    type: str
    count: int = 0
    message_encoding: str = "cdr"
    schema_encoding: str = ""
    definition: str = ""
    qos: list = field(default_factory=list)
    qos_yaml: str = ""
    type_hash: str = ""


class _ChunkError(Exception):
    pass


def _string(buf, pos):
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    if pos + n > len(buf):
        raise _ChunkError("string runs past the end of its record")
    return bytes(buf[pos:pos + n]).decode("utf-8"), pos + n


def _parse_schema(body):
    (sid,) = _U16.unpack_from(body, 0)
    name, p = _string(body, 2)
    enc, p = _string(body, p)
    (n,) = _U32.unpack_from(body, p)
    data = bytes(body[p + 4:p + 4 + n])
    return sid, name, enc, data


def _parse_channel(body):
    cid, sid = struct.unpack_from("<HH", body, 0)
    topic, p = _string(body, 4)
    enc, p = _string(body, p)
    (n,) = _U32.unpack_from(body, p)
    p += 4
    end = p + n
    meta = {}
    while p < end:
        k, p = _string(body, p)
        v, p = _string(body, p)
        meta[k] = v
    return cid, sid, topic, enc, meta


def _decompress(compression, data, size):
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame
        return lz4.frame.decompress(data)
    raise _ChunkError(f"unsupported chunk compression {compression!r}")


def _chunk_header(body):
    """(start, end, uncompressed_size, crc, compression, records_offset, records_length)."""
    start, end, usize, crc = _CHUNK_HEAD.unpack_from(body, 0)
    comp, p = _string(body, _CHUNK_HEAD.size)
    (rlen,) = _U64.unpack_from(body, p)
    p += 8
    if p + rlen > len(body):
        raise _ChunkError("chunk data runs past the end of the chunk record")
    return start, end, usize, crc, comp, p, rlen


def _decode_chunk(body, on_schema, on_channel):
    """Decompress, CRC-check and split a chunk record body -> list of message tuples
    ``(channel_id, sequence, log_time, publish_time, data)``; schema/channel records go to the
    callbacks. Raises _ChunkError on any inconsistency."""
    try:
        start, end, usize, crc, comp, p, rlen = _chunk_header(body)
        raw = bytes(body[p:p + rlen])
        try:
            data = _decompress(comp, raw, usize)
        except _ChunkError:
            raise
        except Exception as e:  # zstd/lz4 errors have library-specific types
            raise _ChunkError(f"{comp} decompression failed ({e})") from None
        if len(data) != usize:
            raise _ChunkError(f"decompressed to {len(data)} bytes, expected {usize}")
        if crc and zlib.crc32(data) != crc:
            raise _ChunkError("CRC mismatch")
        out = []
        view = memoryview(data)
        pos, n = 0, len(data)
        while pos < n:
            if pos + 9 > n:
                raise _ChunkError("truncated record inside chunk")
            op, length = _PREFIX.unpack_from(data, pos)
            pos += 9
            if pos + length > n:
                raise _ChunkError("record inside chunk runs past its end")
            if op == OP_MESSAGE:
                cid, seq, log, pub = _MSG_HEAD.unpack_from(data, pos)
                out.append((cid, seq, log, pub, bytes(view[pos + 22:pos + length])))
            elif op == OP_SCHEMA:
                on_schema(*_parse_schema(view[pos:pos + length]))
            elif op == OP_CHANNEL:
                on_channel(*_parse_channel(view[pos:pos + length]))
            pos += length
        return out
    except _ChunkError:
        raise
    except (struct.error, UnicodeDecodeError, ValueError, IndexError) as e:
        raise _ChunkError(f"malformed chunk ({e})") from None


@dataclass
class _Unit:
    """A chunk, or a message outside chunks, located in the file."""
    offset: int  # of the record's opcode byte
    length: int  # whole record incl. 9-byte prefix
    start: int
    end: int
    channels: Optional[frozenset] = None  # channel ids inside (from chunk index), if known
    loose: Optional[tuple] = None  # decoded message tuple for a message outside chunks


def _fmt_time(ns):
    if ns is None:
        return "-"
    dt = datetime.fromtimestamp(ns // 10**9, tz=timezone.utc)
    return f"{dt.strftime('%b %d %Y %H:%M:%S')}.{ns % 10**9:09d} ({ns / 1e9:.9f})"


class _McapFile:
    """One MCAP file: its channels, schemas, chunk list and counts; iterates its messages."""

    def __init__(self, path, warn):
        self.path = path
        self._warn_cb = warn
        self.warning_count = 0
        self.schemas = {}   # id -> (name, encoding, data)
        self.channels = {}  # id -> (topic, encoding, schema_id, metadata)
        self.counts = {}    # channel id -> count
        self.units: List[_Unit] = []
        self.start = None
        self.end = None
        self.profile = ""
        self.library = ""
        self.damaged = False
        self.chunk_count = 0
        try:
            self.size = os.path.getsize(path)
            self._f = open(path, "rb")
        except OSError as e:
            raise UserError(f"cannot open bag {path}: {e.strerror or e}") from None
        if self.size == 0:
            self._f.close()
            raise UserError(f"bag {path} is empty (0 bytes): not an MCAP file")
        self._m = mmap.mmap(self._f.fileno(), 0, access=mmap.ACCESS_READ)
        if self._m[:8] != MAGIC:
            self.close()
            raise UserError(f"{path} is not an MCAP file (bad magic bytes); "
                            f"give a .mcap bag written by rosbag2 or mike_ros")
        self._read_header()
        status = self._read_summary()
        if status != "ok":
            self._scan(status)

    def _warn(self, text):
        self.warning_count += 1
        self._warn_cb(text)

    def close(self):
        try:
            self._m.close()
        except Exception:
            pass
        self._f.close()

    # -- opening --------------------------------------------------------------------------
    def _read_header(self):
        m = self._m
        if self.size >= 17:
            op, length = _PREFIX.unpack_from(m, 8)
            if op == OP_HEADER and 17 + length <= self.size:
                try:
                    self.profile, p = _string(m[17:17 + length], 0)
                    self.library, _ = _string(m[17:17 + length], p)
                except (_ChunkError, struct.error, UnicodeDecodeError):
                    pass

    def _read_summary(self):
        """Use footer + summary if intact -> "ok"; else "no_footer", "bad_summary" or "unindexed"
        (a complete file without chunk indexes or statistics): the file is then scanned."""
        m, size = self._m, self.size
        if size < 8 + FOOTER_SIZE + 8 or m[size - 8:] != MAGIC:
            return "no_footer"
        op, length, summary_start, _, _ = _FOOTER.unpack_from(m, size - 8 - FOOTER_SIZE)
        if op != OP_FOOTER or length != 20:
            return "no_footer"
        if summary_start == 0:
            return "unindexed"
        if not 8 <= summary_start <= size - 8 - FOOTER_SIZE:
            return "bad_summary"
        schemas, channels, chunk_idx, stats = {}, {}, [], None
        pos, end = summary_start, size - 8 - FOOTER_SIZE
        try:
            while pos < end:
                op, length = _PREFIX.unpack_from(m, pos)
                if pos + 9 + length > end:
                    return "bad_summary"
                body = m[pos + 9:pos + 9 + length]
                if op == OP_SCHEMA:
                    sid, name, enc, data = _parse_schema(body)
                    schemas[sid] = (name, enc, data)
                elif op == OP_CHANNEL:
                    cid, sid, topic, enc, meta = _parse_channel(body)
                    channels[cid] = (topic, enc, sid, meta)
                elif op == OP_STATISTICS:
                    stats = self._parse_statistics(body)
                elif op == OP_CHUNK_INDEX:
                    chunk_idx.append(self._parse_chunk_index(body))
                pos += 9 + length
        except (struct.error, _ChunkError, UnicodeDecodeError, ValueError):
            return "bad_summary"
        if stats is None:
            return "unindexed"
        msg_count, start, end_t, counts = stats
        if msg_count and not chunk_idx:
            return "unindexed"  # messages outside chunks: scan
        units = []
        for start_c, end_c, off, clen, chans in chunk_idx:
            if off + clen > size or clen < 9 or off < 8:
                return "bad_summary"
            units.append(_Unit(off, clen, start_c, end_c, chans))
        self.schemas, self.channels, self.counts = schemas, channels, counts
        self.units = sorted(units, key=lambda u: (u.start, u.offset))
        self.chunk_count = len(units)
        if msg_count:
            self.start, self.end = start, end_t
        return "ok"

    @staticmethod
    def _parse_statistics(body):
        msg_count, _schemas, _chans, _att, _meta, _chunks, start, end = struct.unpack_from(
            "<QHIIIIQQ", body, 0)
        p = struct.calcsize("<QHIIIIQQ")
        (n,) = _U32.unpack_from(body, p)
        p += 4
        counts = {}
        for q in range(p, p + n, 10):
            cid, c = struct.unpack_from("<HQ", body, q)
            counts[cid] = c
        return msg_count, start, end, counts

    @staticmethod
    def _parse_chunk_index(body):
        start, end, off, clen = struct.unpack_from("<QQQQ", body, 0)
        (n,) = _U32.unpack_from(body, 32)
        chans = frozenset(_U16.unpack_from(body, 36 + i)[0] for i in range(0, n, 10))
        return start, end, off, clen, (chans if chans else None)

    def _scan(self, reason):
        """Walk the data section record by record; keep what is complete and valid."""
        self.damaged = reason != "unindexed"
        m, size = self._m, self.size
        pos = 8
        lost_chunks = 0
        ended = False
        while pos < size:
            if size - pos < 9:
                self._warn(f"{self.path}: file ends inside a record header ({size - pos} bytes "
                           f"after offset {pos} dropped; the writer did not finish the file)")
                break
            op, length = _PREFIX.unpack_from(m, pos)
            if op == 0 or op > MAX_OPCODE or pos + 9 + length > size:
                nxt = self._resync(pos + 1)
                if nxt is None and 0 < op <= MAX_OPCODE:
                    what = {OP_CHUNK: "chunk", OP_MESSAGE: "message"}.get(op, "index record")
                    lost = {OP_CHUNK: "the messages in it are lost",
                            OP_MESSAGE: "that message is lost"}.get(op, "no messages lost")
                    self._warn(f"{self.path}: file is truncated: the last {what} at offset {pos} "
                               f"is incomplete ({size - pos} of {9 + length} bytes); {lost}")
                    break
                if nxt is None:
                    self._warn(f"{self.path}: unreadable data from offset {pos} to the end "
                               f"({size - pos} bytes) skipped")
                    break
                self._warn(f"{self.path}: unreadable bytes {pos}..{nxt} skipped (damaged record "
                           f"framing); reading resumes at the next intact chunk")
                pos = nxt
                continue
            body = memoryview(m)[pos + 9:pos + 9 + length]
            try:
                if op == OP_CHUNK:
                    if self._scan_chunk(pos, 9 + length, body):
                        self.chunk_count += 1
                    else:
                        lost_chunks += 1
                elif op == OP_MESSAGE:
                    cid, seq, log, pub = _MSG_HEAD.unpack_from(body, 0)
                    msg = (cid, seq, log, pub, bytes(body[22:]))
                    self.units.append(_Unit(pos, 9 + length, log, log, None, msg))
                    self._count(cid, log, log)
                elif op == OP_SCHEMA:
                    sid, name, enc, data = _parse_schema(body)
                    self.schemas[sid] = (name, enc, data)
                elif op == OP_CHANNEL:
                    cid, sid, topic, enc, meta = _parse_channel(body)
                    self.channels[cid] = (topic, enc, sid, meta)
                elif op in (OP_DATA_END, OP_FOOTER):
                    ended = True
            except (struct.error, _ChunkError, UnicodeDecodeError, ValueError) as e:
                self._warn(f"{self.path}: malformed record (opcode {op}) at offset {pos} "
                           f"skipped ({e})")
            finally:
                body.release()
            pos += 9 + length
            if ended:
                break
        if lost_chunks or self.warning_count:
            self.damaged = True
        if not ended:
            self.damaged = True
            self._warn(f"{self.path}: no summary or footer (the writer did not finish the file: "
                       f"killed, crashed or out of disk space); read {self.chunk_count} complete "
                       f"chunks" + (f", skipped {lost_chunks} damaged" if lost_chunks else ""))
        elif reason != "unindexed":
            self._warn(f"{self.path}: summary section missing or damaged; recovered the data by a "
                       f"full scan ({self.chunk_count} chunks"
                       + (f", skipped {lost_chunks} damaged)" if lost_chunks else ")"))
        self.units.sort(key=lambda u: (u.start, u.offset))
        unknown = {cid for cid in self.counts if cid not in self.channels}
        if unknown:
            lost = sum(self.counts.pop(cid) for cid in unknown)
            self._warn(f"{self.path}: {lost} messages on channels whose definition was lost "
                       f"skipped")

    def _scan_chunk(self, pos, length, body):
        def on_schema(sid, name, enc, data):
            self.schemas[sid] = (name, enc, data)

        def on_channel(cid, sid, topic, enc, meta):
            self.channels[cid] = (topic, enc, sid, meta)

        try:
            msgs = _decode_chunk(body, on_schema, on_channel)
        except _ChunkError as e:
            start, end = _CHUNK_HEAD.unpack_from(body, 0)[:2] if len(body) >= 28 else (0, 0)
            self._warn(f"{self.path}: damaged chunk at offset {pos} ({e}); its messages "
                       f"(log time {start / 1e9:.3f}..{end / 1e9:.3f} s) are lost")
            return False
        if not msgs:
            return True
        lo = min(x[2] for x in msgs)
        hi = max(x[2] for x in msgs)
        chans = frozenset(x[0] for x in msgs)
        for x in msgs:
            self.counts[x[0]] = self.counts.get(x[0], 0) + 1
        self._span(lo, hi)
        self.units.append(_Unit(pos, length, lo, hi, chans))
        return True

    def _count(self, cid, lo, hi):
        self.counts[cid] = self.counts.get(cid, 0) + 1
        self._span(lo, hi)

    def _span(self, lo, hi):
        self.start = lo if self.start is None else min(self.start, lo)
        self.end = hi if self.end is None else max(self.end, hi)

    def _resync(self, pos):
        """Next offset >= pos where a chunk record starts that decodes cleanly, or None."""
        m, size = self._m, self.size
        while True:
            pos = m.find(b"\x06", pos)
            if pos < 0 or pos + 9 > size:
                return None
            _, length = _PREFIX.unpack_from(m, pos)
            if 28 <= length <= size - pos - 9:
                body = memoryview(m)[pos + 9:pos + 9 + length]
                try:
                    _decode_chunk(body, lambda *a: None, lambda *a: None)
                    return pos
                except _ChunkError:
                    pass
                finally:
                    body.release()
            pos += 1

    # -- reading messages -----------------------------------------------------------------
    def _unit_messages(self, unit):
        if unit.loose is not None:
            return [unit.loose]
        body = memoryview(self._m)[unit.offset + 9:unit.offset + unit.length]
        try:
            if self._m[unit.offset] != OP_CHUNK:
                raise _ChunkError("chunk index points at a record that is not a chunk")
            return _decode_chunk(body, self._late_schema, self._late_channel)
        except _ChunkError as e:
            self._warn(f"{self.path}: damaged chunk at offset {unit.offset} ({e}); its messages "
                       f"(log time {unit.start / 1e9:.3f}..{unit.end / 1e9:.3f} s) are lost")
            return []
        finally:
            body.release()

    def _late_schema(self, sid, name, enc, data):
        self.schemas.setdefault(sid, (name, enc, data))

    def _late_channel(self, cid, sid, topic, enc, meta):
        self.channels.setdefault(cid, (topic, enc, sid, meta))

    def messages(self, channel_ids, start_ns, end_ns, file_index):
        """Yield ``(log_time, file_index, order, BagMessage)`` in log-time order."""
        units = [u for u in self.units
                 if (start_ns is None or u.end >= start_ns)
                 and (end_ns is None or u.start < end_ns)
                 and (channel_ids is None or u.channels is None or u.channels & channel_ids)]
        heap = []
        i = 0
        order = 0
        type_of = {}
        while True:
            while i < len(units) and (not heap or units[i].start <= heap[0][0]):
                for cid, seq, log, pub, data in self._unit_messages(units[i]):
                    if channel_ids is not None and cid not in channel_ids:
                        continue
                    if (start_ns is not None and log < start_ns) or \
                            (end_ns is not None and log >= end_ns):
                        continue
                    ch = self.channels.get(cid)
                    if ch is None:
                        continue
                    if cid not in type_of:
                        s = self.schemas.get(ch[2])
                        type_of[cid] = s[0] if s else ""
                    order += 1
                    heap.append((log, order, BagMessage(ch[0], type_of[cid], data, log, pub, seq)))
                i += 1
                heapq.heapify(heap)
            if not heap:
                return
            log, o, msg = heapq.heappop(heap)
            yield (log, file_index, o, msg)


def resolve_paths(path):
    """A bag path -> its MCAP files: a file; a directory (its ``*.mcap`` in split order); a list; or
    a split bag's base name ``run.mcap`` when only ``run_0.mcap``, ``run_1.mcap``, ... exist."""
    if isinstance(path, (list, tuple)):
        out = []
        for p in path:
            out.extend(resolve_paths(p))
        return out
    path = os.fspath(path)
    if os.path.isdir(path):
        files = glob.glob(os.path.join(glob.escape(path), "*.mcap"))
        if not files:
            raise UserError(f"no .mcap files in directory {path}")
        from mike_ros.fsutil import require_regular_file

        return [require_regular_file(f, "bag") for f in sorted(files, key=_split_key)]
    if os.path.exists(path):
        from mike_ros.fsutil import require_regular_file

        return [require_regular_file(path, "bag")]  # a FIFO named x.mcap would block open() for ever
    base = path[:-5] if path.endswith(".mcap") else path
    files = glob.glob(glob.escape(base) + "_*.mcap")
    files = [f for f in files if re.fullmatch(r"_\d+\.mcap", f[len(base):])]
    if files:
        return sorted(files, key=_split_key)
    raise UserError(f"bag {path} does not exist")


def _split_key(p):
    m = re.search(r"_(\d+)\.mcap$", p)
    return (re.sub(r"_\d+\.mcap$", "", p), int(m.group(1)) if m else -1, p)


class BagReader:
    """Read a bag: ``path`` = .mcap file, directory of them, list, or split base name.

    Attributes: ``paths``, ``topics`` (``{name: TopicInfo}``), ``message_count``, ``start_ns``,
    ``end_ns`` (log times of the first/last message, None if empty), ``warnings`` (list of str),
    ``damaged`` (some file had no usable summary). ``warn=True`` also issues each warning through
    :mod:`warnings` as :class:`BagWarning` when it is found.
    """

    def __init__(self, path, warn=True):
        self.warnings = []
        self._emit = warn
        self.paths = resolve_paths(path)
        self.files = []
        try:
            for p in self.paths:
                self.files.append(_McapFile(p, self._warn))
        except BaseException:
            self.close()
            raise
        self.damaged = any(f.damaged for f in self.files)
        self.topics = {}
        for f in self.files:
            for cid, (topic, enc, sid, meta) in sorted(f.channels.items()):
                schema = f.schemas.get(sid, ("", "", b""))
                info = self.topics.get(topic)
                if info is None:
                    qos_yaml = meta.get("offered_qos_profiles", "")
                    try:
                        qos = parse_offered_qos_profiles(qos_yaml)
                    except UserError as e:
                        self._warn(f"{f.path}: topic {topic}: {e}")
                        qos = []
                    info = TopicInfo(topic, schema[0], 0, enc, schema[1],
                                     schema[2].decode("utf-8", "replace"), qos, qos_yaml,
                                     meta.get("topic_type_hash", ""))
                    self.topics[topic] = info
                elif schema[0] and info.type != schema[0]:
                    self._warn(f"{f.path}: topic {topic} has type {schema[0]} here but "
                               f"{info.type} elsewhere; messages keep their file's type")
                info.count += f.counts.get(cid, 0)
        self.message_count = sum(t.count for t in self.topics.values())
        starts = [f.start for f in self.files if f.start is not None]
        ends = [f.end for f in self.files if f.end is not None]
        self.start_ns = min(starts) if starts else None
        self.end_ns = max(ends) if ends else None

    def _warn(self, text):
        if text in self.warnings:
            return
        self.warnings.append(text)
        if self._emit:
            warnings.warn(text, BagWarning, stacklevel=3)

    @property
    def duration_ns(self):
        return 0 if self.start_ns is None else self.end_ns - self.start_ns

    @property
    def size_bytes(self):
        return sum(f.size for f in self.files)

    def messages(self, topics=None, start_ns=None, end_ns=None):
        """Iterate :class:`BagMessage` in log-time order. ``topics``: a name or names (None: all;
        names not in the bag yield nothing); ``start_ns`` inclusive, ``end_ns`` exclusive."""
        if isinstance(topics, str):
            topics = [topics]
        wanted = None if topics is None else set(topics)
        iters = []
        for i, f in enumerate(self.files):
            ids = None
            if wanted is not None:
                ids = frozenset(c for c, ch in f.channels.items() if ch[0] in wanted)
                if not ids:
                    continue
            iters.append(f.messages(ids, start_ns, end_ns, i))
        if len(iters) == 1:
            for item in iters[0]:
                yield item[3]
        else:
            for item in heapq.merge(*iters, key=lambda x: (x[0], x[1], x[2])):
                yield item[3]

    __iter__ = messages

    def summary(self):
        """Plain-data summary (JSON-ready)."""
        return {
            "paths": list(self.paths),
            "size_bytes": self.size_bytes,
            "message_count": self.message_count,
            "start_ns": self.start_ns,
            "end_ns": self.end_ns,
            "duration_s": self.duration_ns / 1e9,
            "topics": {n: {"type": t.type, "count": t.count,
                           "qos": [q.to_dict() for q in t.qos]}
                       for n, t in sorted(self.topics.items())},
            "damaged": self.damaged,
            "warnings": list(self.warnings),
        }

    def info(self):
        """Human summary in the spirit of ``ros2 bag info``."""
        size = self.size_bytes
        for unit in ("B", "KiB", "MiB", "GiB"):
            if size < 1024 or unit == "GiB":
                break
            size /= 1024
        comp = sorted({f.library for f in self.files if f.library})
        lines = [
            f"Files:             {self.paths[0]}",
            *[f"                   {p}" for p in self.paths[1:]],
            f"Bag size:          {size:.1f} {unit}",
            "Storage id:        mcap",
            f"Writer:            {', '.join(comp) if comp else '-'}",
            f"Duration:          {self.duration_ns / 1e9:.9f}s",
            f"Start:             {_fmt_time(self.start_ns)}",
            f"End:               {_fmt_time(self.end_ns)}",
            f"Messages:          {self.message_count}",
        ]
        width = max((len(n) for n in self.topics), default=0)
        label = "Topic information: "
        for n, t in sorted(self.topics.items()):
            lines.append(f"{label}Topic: {n:<{width}} | Type: {t.type} | Count: {t.count} | "
                         f"Serialization Format: {t.message_encoding}")
            label = " " * len(label)
        if not self.topics:
            lines.append(label)
        for w in self.warnings:
            lines.append(f"Warning:           {w}")
        return "\n".join(lines)

    def close(self):
        for f in self.files:
            f.close()
        self.files = []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
