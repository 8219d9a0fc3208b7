"""Tolerant reader for rosbag2 MCAP bags (ours, ``ros2 bag record -s mcap``, or any ``ros2`` MCAP).

The records are parsed by the ``mcap`` library (``mcap.stream_reader.StreamReader`` and its record
classes; chunks are decompressed and CRC-checked by its ``get_chunk_data_stream``; only the Message records
inside a chunk are split here, for speed: :func:`chunk_records`). What this module adds is recovery
around it and trust in nothing unchecked. Each file is read once from start to end at open:

- before each record the framing is checked (a known opcode, the record inside the file); a cut file, a
  garbage stretch or a damaged length field becomes a warning and reading resumes at the next chunk that
  decodes with a matching CRC;
- every chunk is decompressed and its CRC checked (``get_chunk_data_stream``), so a flipped byte is
  found when the bag is opened, not half-way through an analysis; messages are counted from the message
  indexes after each chunk (checked against the chunk header, and against the messages when they are
  read); a chunk that fails loses its messages (counted from those indexes, when they survive);
- the summary section is checked against its CRC (Footer ``summary_crc``) and against what the data
  section holds (message count, chunk index, channel definitions); the data section against
  ``DataEnd.data_section_crc`` when the writer set one;
- a second MCAP file after the first one's footer (two bags concatenated) is read as a further
  *segment* (``BagReader(..., segment=k)`` selects one).

Each loss is a warning (:class:`BagWarning`, also in :attr:`BagReader.warnings`) that also sets
:attr:`BagReader.damaged`; :attr:`BagReader.messages_lost_estimate` says how many messages were lost as
far as the file tells (a lower bound when its end is missing), :attr:`BagReader.complete` whether every
segment ended with a footer. A file that is not MCAP, is empty, or is not a regular file (a FIFO would
block) is a one-line :class:`~mike_ros.errors.UserError`.

Messages come out in log-time order (ties: file order), across all files of a split bag.
"""

import glob
import hashlib
import heapq
import io
import mmap
import os
import re
import stat
import struct
import warnings
import zlib
from dataclasses import dataclass, field
from datetime import datetime, timezone
from typing import NamedTuple, Optional

import yaml
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, Message, MessageIndex, \
    Metadata, Schema, Statistics
from mcap.data_stream import ReadDataStream
from mcap.stream_reader import CRCValidationError, StreamReader, get_chunk_data_stream

from mike_ros.bag.qos import parse_offered_qos_profiles
from mike_ros.errors import UserError

MAGIC = b"\x89MCAP0\r\n"
_PREFIX = struct.Struct("<BQ")
_MSG_HEAD = struct.Struct("<HIQQ")  # Message record: channel id, sequence, log time, publish time
_KNOWN = frozenset(int(o) for o in Opcode)
_DATA_END_SIZE = 9 + 4
_FOOTER_SIZE = 9 + 8 + 8 + 4
_PARSE_ERRORS = (McapError, struct.error, UnicodeDecodeError, ValueError, EOFError)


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


@dataclass
class _Unit:
    """A readable chunk, or a message outside chunks, located in the file."""
    offset: int  # of the record's opcode byte
    length: int  # whole record incl. 9-byte prefix
    start: int
    end: int
    channels: Optional[frozenset] = None
    loose: Optional[Message] = None
    index: Optional[dict] = None  # channel id -> sorted log times, from the message indexes after it


def _fmt_time(ns):
    if ns is None:
        return "-"
    dt = datetime.fromtimestamp(ns // 10**9, tz=timezone.utc)
    return f"{dt.strftime('%b %d %Y %H:%M:%S')}.{ns % 10**9:09d} ({ns / 1e9:.9f})"


def _chunk_error(e):
    if isinstance(e, CRCValidationError):
        return "CRC mismatch"
    return f"{type(e).__name__}: {e}" if str(e) else type(e).__name__


def chunk_records(chunk, validate_crc=True):
    """The Message, Schema and Channel records of a chunk. mcap decompresses it and checks its CRC and
    parses Schema and Channel records; Message records, the hot loop, are split here with one struct:
    mcap's ``breakup_chunk`` (``Message.read``, five stream reads per message) made reading a bag 3.4x
    slower (100k JointState messages: 19 s against 5.7 s on this machine)."""
    stream, n = get_chunk_data_stream(chunk, validate_crc=validate_crc)
    data = stream.read(n)
    view, pos, out = memoryview(data), 0, []
    while pos < n:
        op, length = _PREFIX.unpack_from(data, pos)
        pos += 9
        end = pos + length
        if end > n:
            raise ValueError("a record inside the chunk runs past its end")
        if op == Opcode.MESSAGE:
            cid, seq, log, pub = _MSG_HEAD.unpack_from(data, pos)
            out.append(Message(cid, log, bytes(view[pos + 22:end]), pub, seq))
        elif op in (Opcode.SCHEMA, Opcode.CHANNEL):
            out.append((Schema if op == Opcode.SCHEMA else Channel).read(ReadDataStream(io.BytesIO(data[pos:end]))))
        pos = end
    return out


def open_regular(path):
    """Open ``path`` for reading if it is a regular file (a FIFO or device would block or never end)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as e:
        raise UserError(f"cannot open bag {path}: {e.strerror or e}") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        raise UserError(f"bag {path} is not a regular file (a FIFO, device or socket): give a .mcap file")
    # (resolve_paths already refuses these through mike_ros.fsutil; this fstat of the opened descriptor
    # closes the window between that check and the open, and covers files listed in metadata.yaml)
    os.set_blocking(fd, True)
    return os.fdopen(fd, "rb"), st.st_size


class _Segment:
    """One MCAP file (or one of several concatenated in a file), read and checked at open."""

    def __init__(self, path, m, base, warn):
        self.path, self._m, self.base, self._warn_cb = path, m, base, warn
        self.schemas, self.channels, self.counts = {}, {}, {}  # id -> Schema / Channel; channel id -> n
        self.units, self.metadata = [], {}
        self.start = self.end = None
        self.profile = self.library = ""
        self.chunk_count = 0
        self.lost = 0  # messages lost, as far as the file tells
        self.complete = False  # the data section ended and a footer followed
        self.next_segment = None  # offset of a further MCAP file after this one
        self.end_offset = len(m)
        self.damaged = False
        self._scan()

    @property
    def size(self):
        return self.end_offset - self.base

    def _warn(self, text):
        self.damaged = True
        self._warn_cb(text)

    def _where(self, pos):
        return f"{self.path}" + (f" (recording at offset {self.base})" if self.base else "")

    # -- one pass over the file ---------------------------------------------------------------
    def _scan(self):
        m, size = self._m, len(self._m)
        pos, in_summary, footer, data_end = self.base + 8, False, None, None
        summary = dict(schemas={}, channels={}, stats=None, chunks=[])
        lost_chunks, last_lost, pending = [], False, None  # pending: (unit, chunk) awaiting its indexes
        where = self._where(pos)
        while pos < size:
            if size - pos < 9:
                self._warn(f"{where}: file ends inside a record header ({size - pos} bytes after offset "
                           f"{pos} dropped; the writer did not finish the file)")
                break
            if m[pos:pos + 9] == MAGIC + b"\x01":  # another MCAP file begins where a record should
                self._warn(f"{where}: a further MCAP file starts at offset {pos}, before this one ended (a "
                           f"truncated bag with another one appended)")
                self.next_segment = pos
                break
            op, length = _PREFIX.unpack_from(m, pos)
            if op not in _KNOWN or pos + 9 + length > size:
                pending = self._settle(pending)
                if op in _KNOWN and op != Opcode.HEADER and self._resync(pos + 1) is None:
                    what = {Opcode.CHUNK: "chunk", Opcode.MESSAGE: "message"}.get(op, "record")
                    self._estimate_truncated(op, length)
                    self._warn(f"{where}: file is truncated: the last {what} at offset {pos} is incomplete "
                               f"({size - pos} of {9 + length} bytes)")
                    break
                pos = self._skip_garbage(pos, where)
                if pos is None:
                    break
                last_lost = False
                continue
            try:
                rec = next(StreamReader(io.BytesIO(m[pos:pos + 9 + length]), skip_magic=True,
                                        emit_chunks=True, record_size_limit=None).records)
            except StopIteration:
                rec = None
            except _PARSE_ERRORS as e:
                if self._cut_by_next_file(pos, length, where):
                    break
                self._warn(f"{where}: malformed record (opcode {op}) at offset {pos} skipped ({e})")
                pos += 9 + length
                continue
            if not isinstance(rec, (Chunk, Message, Metadata)) and self._cut_by_next_file(pos, length, where):
                break  # a record with no payload of its own holds another file's start: it was cut there
            if not isinstance(rec, MessageIndex):
                pending = self._settle(pending)
            if isinstance(rec, Chunk):
                unit = self._chunk(pos, 9 + length, rec)
                last_lost, pending = unit is None, (unit, rec) if unit else None
                if last_lost:
                    lost_chunks.append(pos)
                    if self._cut_by_next_file(pos, length, where):
                        self._estimate_truncated(op, self.next_segment - pos - 9)
                        break
            elif isinstance(rec, MessageIndex):
                if last_lost:
                    self.lost += len(rec.records)
                elif pending is not None and rec.records:
                    pending[0].index[rec.channel_id] = sorted(t for t, _ in rec.records)
            elif isinstance(rec, (Schema, Channel)):
                if in_summary:
                    summary["schemas" if isinstance(rec, Schema) else "channels"][rec.id] = rec
                else:
                    self._define(rec, where)
            elif isinstance(rec, Message):
                self.units.append(_Unit(pos, 9 + length, rec.log_time, rec.log_time, None, rec))
                self._count(rec.channel_id, rec.log_time, rec.log_time)
            elif isinstance(rec, Header):
                self.profile, self.library = rec.profile, rec.library
            elif isinstance(rec, Metadata):
                self.metadata[rec.name] = dict(rec.metadata)
            elif isinstance(rec, Statistics):
                summary["stats"] = rec
            elif isinstance(rec, ChunkIndex):
                summary["chunks"].append(rec)
            elif isinstance(rec, DataEnd):
                in_summary, data_end = True, (pos, rec)
            elif isinstance(rec, Footer):
                footer = (pos, rec)
                pos += 9 + length
                if m[pos:pos + 8] == MAGIC:
                    pos += 8
                else:
                    self._warn(f"{where}: the closing magic bytes after the footer are missing or damaged")
                    pos = size
                break
            pos += 9 + length
        self._settle(pending)
        self.complete = footer is not None and data_end is not None
        if footer is None:
            self.end_offset = self.next_segment or size
            self._warn(f"{where}: no summary or footer (the writer did not finish the file: killed, "
                       f"crashed or out of disk space); read {self.chunk_count} complete chunks"
                       + (f", skipped {len(lost_chunks)} damaged" if lost_chunks else ""))
        else:
            self.end_offset = min(pos, size)
            self._check_summary(footer, data_end, summary, lost_chunks, where)
        if footer is not None and pos < size:
            nxt = m.find(MAGIC, pos)
            if nxt == pos:
                self.next_segment = pos
            else:
                self._warn(f"{where}: {size - pos} bytes after the end of the MCAP data (offset {pos}) "
                           f"are not an MCAP file and were ignored")
                if nxt > 0:
                    self.next_segment = nxt
        self.units.sort(key=lambda u: (u.start, u.offset))
        if any(cid not in self.channels for cid in self.counts):  # definitions only inside chunks
            for u in self.units:
                if u.index:
                    self._decode(u, self._read_chunk(u), count=False)
        unknown = [cid for cid in self.counts if cid not in self.channels]
        if unknown:
            n = sum(self.counts.pop(cid) for cid in unknown)
            self.lost += n
            self._warn(f"{where}: {n} messages on channels whose definition was lost skipped")

    def _cut_by_next_file(self, pos, length, where):
        """A record that failed to decode and has the start of another MCAP file inside it was cut off
        there (a truncated bag with another appended): the segment ends, the next one starts."""
        inner = self._m.find(MAGIC + b"\x01", pos + 9, pos + 9 + length)
        if inner < 0:
            return False
        self._warn(f"{where}: the record at offset {pos} is cut off: a further MCAP file starts inside it at "
                   f"offset {inner} (a truncated bag with another one appended)")
        self.next_segment = inner
        return True

    def _skip_garbage(self, pos, where):
        """Bad framing at ``pos``: the next intact chunk or MCAP start, or None (warned either way)."""
        nxt = self._resync(pos + 1)
        if nxt is None:
            self._warn(f"{where}: unreadable data from offset {pos} to the end ({len(self._m) - pos} bytes) "
                       f"skipped")
            return None
        kind, at = nxt
        if kind == "magic":
            self._warn(f"{where}: unreadable bytes {pos}..{at} skipped; a further MCAP file starts at {at}")
            self.next_segment = at
            return None
        self._warn(f"{where}: unreadable bytes {pos}..{at} skipped (damaged record framing); reading resumes "
                   f"at the next intact chunk")
        return at

    def _resync(self, pos):
        """``("chunk", offset)`` of the next record at or after ``pos`` that is a chunk decoding with a
        matching CRC, or ``("magic", offset)`` of a further MCAP file if that comes first; else None."""
        m, size = self._m, len(self._m)
        magic = m.find(MAGIC + b"\x01", pos)
        while True:
            pos = m.find(b"\x06", pos, magic if magic >= 0 else size)
            if pos < 0 or pos + 9 > size:
                return ("magic", magic) if magic >= 0 else None
            _, length = _PREFIX.unpack_from(m, pos)
            if 28 <= length <= size - pos - 9:
                try:
                    chunk = next(StreamReader(io.BytesIO(m[pos:pos + 9 + length]), skip_magic=True,
                                              emit_chunks=True, record_size_limit=None).records)
                    if isinstance(chunk, Chunk) and chunk.uncompressed_crc:
                        chunk_records(chunk)
                        return ("chunk", pos)
                except Exception:  # any decoding failure: not a chunk start
                    pass
            pos += 1

    def _estimate_truncated(self, op, length):
        """Messages in the cut-off last chunk, at the density of the chunks that were read."""
        chunks = [u for u in self.units if u.loose is None]
        if op == Opcode.MESSAGE:
            self.lost += 1
        elif op == Opcode.CHUNK and chunks:
            n = sum(self.counts.values())
            self.lost += max(1, round(n * (9 + length) / sum(u.length for u in chunks)))
        elif op == Opcode.CHUNK:
            self.lost += 1

    def _chunk(self, pos, length, chunk):
        """Decompress and CRC-check a chunk (the mcap library); its unit, or None if it is lost. Its
        messages are counted from the message indexes after it (see :meth:`_settle`)."""
        try:
            _, n = get_chunk_data_stream(chunk, validate_crc=True)
            if n != chunk.uncompressed_size:
                raise ValueError(f"decompressed to {n} bytes, the header says {chunk.uncompressed_size}")
        except Exception as e:  # zstd/lz4/mcap errors have library-specific types
            self._warn(f"{self._where(pos)}: damaged chunk at offset {pos} ({_chunk_error(e)}); its messages "
                       f"(log time {chunk.message_start_time / 1e9:.3f}..{chunk.message_end_time / 1e9:.3f} s) "
                       f"are lost")
            return None
        self.chunk_count += 1
        unit = _Unit(pos, length, chunk.message_start_time, chunk.message_end_time, index={})
        self.units.append(unit)
        return unit

    def _settle(self, pending):
        """A chunk's message indexes are all read: count its messages from them (checked against the
        chunk header's time range; against the messages themselves when they are read), or, without
        indexes, from the decoded chunk. Returns None (the new ``pending``)."""
        if pending is None:
            return None
        unit, chunk = pending
        if not unit.index:
            unit.index = None
            self._decode(unit, chunk)
            return None
        lo = min(t[0] for t in unit.index.values())
        hi = max(t[-1] for t in unit.index.values())
        if (lo, hi) != (unit.start, unit.end):
            self._warn(f"{self._where(unit.offset)}: the chunk at offset {unit.offset} and its message indexes "
                       f"disagree on its time range (a damaged header or index record)")
        unit.start, unit.end, unit.channels = lo, hi, frozenset(unit.index)
        for cid, times in unit.index.items():
            self.counts[cid] = self.counts.get(cid, 0) + len(times)
        self._span(lo, hi)
        return None

    def _decode(self, unit, chunk, count=True):
        """Messages and definitions from the chunk itself (no message indexes to count from)."""
        times = {}
        for r in chunk_records(chunk, validate_crc=False):  # its CRC was checked in _chunk
            if isinstance(r, Message):
                times.setdefault(r.channel_id, []).append(r.log_time)
            else:
                self._define(r, self._where(unit.offset))
        if not count:
            return
        if not times:
            self.units.remove(unit)
            return
        for cid, t in times.items():
            self.counts[cid] = self.counts.get(cid, 0) + len(t)
        lo, hi = min(min(t) for t in times.values()), max(max(t) for t in times.values())
        if (lo, hi) != (unit.start, unit.end):
            self._warn(f"{self._where(unit.offset)}: the header of the chunk at offset {unit.offset} does not "
                       f"match its messages' time range (damaged header); its messages were read")
        unit.start, unit.end, unit.channels = lo, hi, frozenset(times)
        self._span(lo, hi)

    def _read_chunk(self, unit):
        return next(StreamReader(io.BytesIO(self._m[unit.offset:unit.offset + unit.length]), skip_magic=True,
                                 emit_chunks=True, record_size_limit=None).records)

    def _define(self, rec, where):
        table = self.schemas if isinstance(rec, Schema) else self.channels
        old = table.get(rec.id)
        if old is None:
            table[rec.id] = rec
        elif old != rec:
            kind = type(rec).__name__.lower()
            self._warn(f"{where}: {kind} {rec.id} is defined differently in two places in the file "
                       f"(damaged record); the first definition is used")

    def _count(self, cid, lo, hi):
        self.counts[cid] = self.counts.get(cid, 0) + 1
        self._span(lo, hi)

    def _span(self, lo, hi):
        self.start = lo if self.start is None else min(self.start, lo)
        self.end = hi if self.end is None else max(self.end, hi)

    def _check_summary(self, footer, data_end, summary, lost_chunks, where):
        """The summary must match its CRC and what the data section holds."""
        m = self._m
        fpos, f = footer
        if data_end is None:
            self._warn(f"{where}: footer without a data end record")
            return
        dpos, d = data_end
        if d.data_section_crc and zlib.crc32(m[self.base:dpos]) != d.data_section_crc:
            self._warn(f"{where}: data section CRC mismatch (some record outside the chunks is damaged)")
        if f.summary_start == 0:
            return
        start = self.base + f.summary_start
        if start != dpos + _DATA_END_SIZE:
            self._warn(f"{where}: the footer points at offset {start} for the summary, which starts at "
                       f"{dpos + _DATA_END_SIZE} (damaged footer); the data was read without it")
            return
        if f.summary_crc and zlib.crc32(m[start:fpos + _FOOTER_SIZE - 4]) != f.summary_crc:
            self._warn(f"{where}: summary section CRC mismatch (damaged index or statistics); the data was "
                       f"read without it")
            return
        got = sum(self.counts.values())
        st = summary["stats"]
        if st is not None and st.message_count != got + self.lost:
            if st.message_count > got:
                self.lost = max(self.lost, st.message_count - got)
                self._warn(f"{where}: the summary counts {st.message_count} messages, {got} were readable")
            else:
                self._warn(f"{where}: the summary counts {st.message_count} messages, but {got} were read")
        index = {(self.base + c.chunk_start_offset, c.chunk_length) for c in summary["chunks"]}
        found = {(u.offset, u.length) for u in self.units if u.loose is None} | {(p, None) for p in lost_chunks}
        if summary["chunks"] and {o for o, _ in index} != {o for o, _ in found}:
            self._warn(f"{where}: the summary's chunk index lists {len(index)} chunks, the file holds "
                       f"{len(found)} at other offsets")
        for cid, ch in summary["channels"].items():
            if cid in self.channels and self.channels[cid] != ch:
                self._warn(f"{where}: channel {cid} differs between the data section and the summary; "
                           f"the summary's (CRC-checked) definition is used")
                self.channels[cid] = ch
            self.channels.setdefault(cid, ch)
        for sid, s in summary["schemas"].items():
            if sid in self.schemas and self.schemas[sid] != s:
                self._warn(f"{where}: schema {sid} differs between the data section and the summary; the "
                           f"summary's (CRC-checked) definition is used")
                self.schemas[sid] = s
            self.schemas.setdefault(sid, s)

    # -- reading messages ---------------------------------------------------------------------
    def _unit_messages(self, unit):
        if unit.loose is not None:
            return [unit.loose]
        try:
            msgs = [r for r in chunk_records(self._read_chunk(unit)) if isinstance(r, Message)]
        except Exception as e:  # the file changed after it was opened
            self._warn(f"{self.path}: chunk at offset {unit.offset} became unreadable ({_chunk_error(e)}); "
                       f"its messages are lost")
            return []
        if unit.index is not None:
            times = {}
            for r in msgs:
                times.setdefault(r.channel_id, []).append(r.log_time)
            if {c: sorted(t) for c, t in times.items()} != unit.index:
                self._warn(f"{self.path}: the message indexes after the chunk at offset {unit.offset} do not "
                           f"match its messages (a damaged index record); the messages were read, the "
                           f"counts may be off")
        return msgs

    def messages(self, channel_ids, start_ns, end_ns, file_index):
        """Yield ``(log_time, file_index, order, BagMessage)`` in log-time order."""
        units = [u for u in self.units
                 if (start_ns is None or u.end >= start_ns) and (end_ns is None or u.start < end_ns)
                 and (channel_ids is None or u.channels is None or u.channels & channel_ids)]
        type_of = {cid: (self.schemas[ch.schema_id].name if ch.schema_id in self.schemas else "")
                   for cid, ch in self.channels.items()}
        heap, i, order = [], 0, 0
        while True:
            while i < len(units) and (not heap or units[i].start <= heap[0][0]):
                for r in self._unit_messages(units[i]):
                    cid, log = r.channel_id, r.log_time
                    if (channel_ids is not None and cid not in channel_ids) or cid not in self.channels \
                            or (start_ns is not None and log < start_ns) or (end_ns is not None and log >= end_ns):
                        continue
                    order += 1
                    heap.append((log, order, BagMessage(self.channels[cid].topic, type_of[cid], r.data, log,
                                                        r.publish_time, r.sequence)))
                i += 1
                heapq.heapify(heap)
            if not heap:
                return
            log, o, msg = heapq.heappop(heap)
            yield (log, file_index, o, msg)


def resolve_paths(path):
    """A bag path -> its MCAP files: a file; a directory (the files its rosbag2 ``metadata.yaml`` lists,
    else its ``*.mcap`` in split order); a list; or a split bag's name ``run.mcap`` when the rosbag2
    directory ``run/`` or the files ``run_0.mcap``, ``run_1.mcap``, ... exist."""
    if isinstance(path, (list, tuple)):
        return [f for p in path for f in resolve_paths(p)]
    path = os.fspath(path)
    if os.path.isdir(path):
        listed = _metadata_files(path)
        if listed:
            return listed
        files = glob.glob(os.path.join(glob.escape(path), "*.mcap"))
        if not files:
            raise UserError(f"no .mcap files in directory {path}")
        from mike_ros.fsutil import require_regular_file

        return [require_regular_file(f, "bag") for f in sorted(files, key=_split_key)]
    if os.path.lexists(path):
        from mike_ros.fsutil import require_regular_file

        return [require_regular_file(path, "bag")]  # a FIFO named x.mcap would block open() for ever
    base = path[:-5] if path.endswith(".mcap") else path
    if os.path.isdir(base) and _metadata_files(base):  # a split bag written as a rosbag2 directory
        return _metadata_files(base)
    files = [f for f in glob.glob(glob.escape(base) + "_*.mcap") if re.fullmatch(r"_\d+\.mcap", f[len(base):])]
    if files:
        return sorted(files, key=_split_key)
    raise UserError(f"bag {path} does not exist")


def _metadata_files(directory):
    """The existing files a rosbag2 ``metadata.yaml`` in ``directory`` lists, in its order ([] if none)."""
    try:
        with open(os.path.join(directory, "metadata.yaml"), encoding="utf-8") as f:
            info = yaml.safe_load(f)["rosbag2_bagfile_information"]
        names = [str(p) for p in info["relative_file_paths"]]
    except (OSError, ValueError, KeyError, TypeError, yaml.YAMLError):
        return []
    files = [os.path.join(directory, n) for n in names]
    return files if files and all(os.path.isfile(f) for f in files) else []


def _split_key(p):
    m = re.search(r"_(\d+)\.mcap$", p)
    return (re.sub(r"_\d+\.mcap$", "", p), int(m.group(1)) if m else -1, p)


class BagReader:
    """Read a bag: ``path`` = .mcap file, directory of them (rosbag2 layout), list, or split base name.

    Attributes: ``paths``, ``topics`` (``{name: TopicInfo}``), ``message_count`` (readable messages),
    ``start_ns``, ``end_ns`` (log times of the first/last message, None if empty), ``warnings`` (list of
    str), ``damaged`` (anything was unreadable, inconsistent or lost, also while iterating),
    ``messages_lost_estimate``, ``complete`` (every file ended with a footer), ``segment_count``
    (MCAP recordings found; > number of files when bags were concatenated), ``ros_distro``.
    ``segment``: read only that recording (0-based) of a single file. ``warn=True`` also issues each
    warning through :mod:`warnings` as :class:`BagWarning` when it is found.
    """

    def __init__(self, path, warn=True, segment=None):
        self.warnings = []
        self.damaged = False
        self._emit = warn
        self.paths = resolve_paths(path)
        self.files, self._handles = [], []
        try:
            for p in self.paths:
                self._open(p)
        except BaseException:
            self.close()
            raise
        self.segment_count = len(self.files)
        if segment is not None:
            if len(self.paths) != 1 or not 0 <= segment < len(self.files):
                self.close()
                raise UserError(f"bag {path} holds {len(self.files)} recording(s) in {len(self.paths)} file(s); "
                                f"there is no single-file recording number {segment}")
            self.files = [self.files[segment]]
            self.damaged = self.files[0].damaged
        self.topics = {}
        for f in self.files:
            for cid, ch in sorted(f.channels.items()):
                schema = f.schemas.get(ch.schema_id)
                name, enc, text = (schema.name, schema.encoding, schema.data) if schema else ("", "", b"")
                info = self.topics.get(ch.topic)
                if info is None:
                    qos_yaml = ch.metadata.get("offered_qos_profiles", "")
                    try:
                        qos = parse_offered_qos_profiles(qos_yaml)
                    except UserError as e:
                        self._warn(f"{f.path}: topic {ch.topic}: {e}")
                        qos = []
                    info = TopicInfo(ch.topic, name, 0, ch.message_encoding, enc, text.decode("utf-8", "replace"),
                                     qos, qos_yaml, ch.metadata.get("topic_type_hash", ""))
                    self.topics[ch.topic] = info
                elif name and info.type != name:
                    self._warn(f"{f.path}: topic {ch.topic} has type {name} here but {info.type} elsewhere; "
                               f"messages keep their file's type")
                info.count += f.counts.get(cid, 0)
        self.message_count = sum(t.count for t in self.topics.values())
        starts = [f.start for f in self.files if f.start is not None]
        ends = [f.end for f in self.files if f.end is not None]
        self.start_ns = min(starts) if starts else None
        self.end_ns = max(ends) if ends else None

    def _open(self, p):
        fh, size = open_regular(p)
        self._handles.append(fh)
        if size == 0:
            raise UserError(f"bag {p} is empty (0 bytes): not an MCAP file")
        m = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
        self._handles.append(m)
        if m[:8] != MAGIC:
            raise UserError(f"{p} is not an MCAP file (bad magic bytes); give a .mcap bag written by rosbag2 "
                            f"or mike_ros")
        base = 0
        while base is not None:
            seg = _Segment(p, m, base, self._warn)
            self.files.append(seg)
            base = seg.next_segment
        if len(self.files) > 1 and any(f.path == p and f.base for f in self.files):
            n = sum(f.path == p for f in self.files)
            self._warn(f"{p} holds {n} MCAP recordings one after the other (concatenated files); all were "
                       f"read")

    def _warn(self, text):
        self.damaged = True
        if text in self.warnings:
            return
        self.warnings.append(text)
        if self._emit:
            warnings.warn(text, BagWarning, stacklevel=3)

    @property
    def messages_lost_estimate(self):
        return sum(f.lost for f in self.files)

    @property
    def complete(self):
        return all(f.complete for f in self.files)

    @property
    def ros_distro(self):
        for f in self.files:
            md = f.metadata.get("rosbag2", {})
            try:
                distro = (yaml.safe_load(md.get("serialized_metadata", "")) or {}).get("ros_distro")
            except (yaml.YAMLError, AttributeError):
                distro = None
            if distro or md.get("ROS_DISTRO"):
                return distro or md["ROS_DISTRO"]
        return None

    def content_digest(self):
        """SHA-256 of the bytes of the recordings read (the same bag under two names has the same one)."""
        h = hashlib.sha256()
        for f in self.files:
            h.update(f._m[f.base:f.end_offset])
        return h.hexdigest()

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
                ids = frozenset(c for c, ch in f.channels.items() if ch.topic in wanted)
                if not ids:
                    continue
            iters.append(f.messages(ids, start_ns, end_ns, i))
        for item in (iters[0] if len(iters) == 1 else heapq.merge(*iters, key=lambda x: x[:3])):
            yield item[3]

    __iter__ = messages

    def summary(self):
        """Plain-data summary (JSON-ready)."""
        return {
            "paths": list(self.paths), "size_bytes": self.size_bytes, "message_count": self.message_count,
            "start_ns": self.start_ns, "end_ns": self.end_ns, "duration_s": self.duration_ns / 1e9,
            "ros_distro": self.ros_distro,
            "topics": {n: {"type": t.type, "count": t.count, "qos": [q.to_dict() for q in t.qos]}
                       for n, t in sorted(self.topics.items())},
            "damaged": self.damaged, "complete": self.complete,
            "messages_lost_estimate": self.messages_lost_estimate, "warnings": list(self.warnings),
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
            f"ROS Distro:        {self.ros_distro or 'unknown'}",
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
        for h in reversed(self._handles):
            try:
                h.close()
            except (OSError, BufferError, ValueError):
                pass
        self._handles, self.files = [], []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
