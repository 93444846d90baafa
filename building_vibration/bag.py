# Copyright 2026 building_vibration developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
rosbag2-compatible MCAP logs: a crash-safe writer, a tolerant reader, and recovery.

What a file holds (the layout ``ros2 bag record -s mcap`` of Jazzy writes; see
docs/recording.md): header profile ``ros2``; one ``ros2msg`` schema per type with its
dependencies (:func:`building_vibration.msgdefs.schema_text`); one channel per topic with
message encoding ``cdr`` and the metadata keys ``offered_qos_profiles`` and
``topic_type_hash``; messages with log_time = receive time and publish_time = send time
[ns since the UNIX epoch] holding the full CDR payload; a metadata record ``rosbag2``
(key ``serialized_metadata``) at open and at close; chunk indexes, statistics and the
summary.  A run directory also holds ``metadata.yaml`` so ``ros2 bag play <dir>`` works.

- :class:`BagWriter`: flushes and fsyncs the open chunk at least every
  ``flush_interval`` seconds (a killed writer loses at most that), splits by size and by
  duration into numbered files, writes metadata atomically (temporary file + rename).
- :func:`read_bag`: every message of a file or run directory, counting what it skips;
  reads a file without a summary (a killed recording) by streaming it.
- :func:`recover`: rewrites a damaged or unfinished file into a complete, indexed file
  with its metadata; the input is never modified.

No ROS import: the bytes come from the caller (a ``raw=True`` subscription or
:mod:`building_vibration.cdr`).
"""

from __future__ import annotations

import io
import os
import struct
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Iterable, Iterator, NamedTuple, Sequence

import lz4.frame
import yaml
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Message, MessageIndex, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from building_vibration.errors import BuildingVibrationError
from building_vibration.msgdefs import (
    MessageDefinitionError,
    QosProfile,
    qos_yaml,
    schema_text,
    type_hash,
)

__all__ = ["BagError", "BagWriteError", "BagWriter", "TopicInfo", "BagMessage", "BagContents",
           "read_bag", "iter_bag", "scan_bag", "recover", "bag_files", "COMPRESSION", "ROS_DISTRO",
           "bag_metadata"]

ROS_DISTRO = "jazzy"
LIBRARY = "building_vibration"
COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
               "none": CompressionType.NONE}
_MAGIC = b"\x89MCAP0\r\n"
#: what the mcap reader and the decompressors raise on damaged bytes (a truncated record
#: surfaces as struct.error, a bad zstd/lz4 frame as their own errors)
_READ_ERRORS = (McapError, ValueError, EOFError, KeyError, IndexError, OSError, struct.error,
                RuntimeError, OverflowError, MemoryError, zstandard.ZstdError)


class BagError(BuildingVibrationError):
    """A log that cannot be read or written as asked; the message says why."""


class BagWriteError(BagError):
    """Writing failed (disk full, unwritable directory); what was flushed stays readable."""


@dataclass
class TopicInfo:
    """A recorded topic: name, type, serialization, QoS, type hash and message count."""

    name: str
    type: str
    offered_qos_profiles: str = ""
    type_description_hash: str = ""
    serialization_format: str = "cdr"
    message_count: int = 0

    def metadata_entry(self) -> dict:
        return {"topic_metadata": {"name": self.name, "type": self.type,
                                   "serialization_format": self.serialization_format,
                                   "offered_qos_profiles": self.offered_qos_profiles,
                                   "type_description_hash": self.type_description_hash},
                "message_count": self.message_count}


@dataclass
class _FileInfo:
    path: str
    start_ns: int | None = None
    end_ns: int | None = None
    count: int = 0

    def entry(self) -> dict:
        start = self.start_ns or 0
        return {"path": self.path, "starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": (self.end_ns or start) - start},
                "message_count": self.count}


def bag_metadata(topics: list[TopicInfo], files: list[_FileInfo],
                 custom_data: dict | None = None) -> dict:
    """rosbag2's bag information (version 9) for the topics and files written."""
    starts = [f.start_ns for f in files if f.start_ns is not None]
    ends = [f.end_ns for f in files if f.end_ns is not None]
    start = min(starts) if starts else 0
    end = max(ends) if ends else start
    return {"version": 9, "storage_identifier": "mcap",
            "duration": {"nanoseconds": end - start},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": sum(t.message_count for t in topics),
            "topics_with_message_count": [t.metadata_entry() for t in topics],
            # MCAP chunk compression is storage-level: rosbag2 then records no (message or
            # file) compression here, and readers must not decompress the payloads.
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [f.path for f in files],
            "files": [f.entry() for f in files],
            "custom_data": dict(custom_data or {}),
            "ros_distro": ROS_DISTRO}


def _dump(data) -> str:
    return yaml.safe_dump(data, sort_keys=False, width=10 ** 6)


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    tmp.replace(path)


# A Message record's fixed part: opcode, record length, channel id, sequence, log time,
# publish time (MCAP specification, "Message"); the data follow.
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
_MESSAGE_OPCODE = 0x05
_MESSAGE_FIXED = _MESSAGE_HEAD.size - 9  # the length counts what follows the length


def _fast_writer_parts(writer: Writer):
    """
    The mcap Writer's chunk state for :func:`append_messages`, or None.

    mcap (1.6) adds a message in pure Python through a Message object, a RecordBuilder
    of struct calls and a per-message chunk check, and writes each message's index
    entry by two more calls when the chunk closes: about 10 us a message here, at 24,000
    messages a second in a run at 20 times real time.  The parts reached here are its
    private statistics, chunk builder, chunk size and chunk check; test_bag.py checks
    that they are still there and that a file written through them is the same bytes
    as one written by ``add_message``.  Without them (another mcap), None: the caller
    uses ``add_message``.
    """
    try:
        parts = (writer._Writer__statistics, writer._Writer__chunk_size,  # type: ignore
                 writer._Writer__maybe_finalize_chunk)  # type: ignore[attr-defined]
        chunk = writer._Writer__chunk_builder  # type: ignore[attr-defined]
    except AttributeError:
        return None
    if chunk is None or not all(hasattr(chunk, a) for a in (
            "message_indices", "record_writer", "num_messages", "message_start_time",
            "message_end_time")):
        return None
    return parts


class _PackedIndex(MessageIndex):
    """A MessageIndex that writes its entries with one struct call (the same bytes)."""

    def write(self, stream: RecordBuilder) -> None:
        stream.start_record(Opcode.MESSAGE_INDEX)
        stream.write2(self.channel_id)
        stream.write4(len(self.records) * 16)
        flat = [value for entry in self.records for value in entry]
        stream.write(struct.pack(f"<{len(flat)}Q", *flat))
        stream.finish_record()


def append_records(writer: Writer, records: Iterable[tuple[int, int, int, bytes]],
                   parts=None) -> None:
    """
    ``writer.add_message(channel, log_time, data, publish_time)`` for every record.

    ``records`` yields (channel, log_time, publish_time, data).  The same Message
    records, indexes, statistics and chunk boundaries, with one struct call a message
    (about 3 times faster, chunk compression included); through ``add_message`` where
    the writer's parts are not the expected ones (:func:`_fast_writer_parts`; ``parts``
    is its result for this writer, if known).
    """
    parts = _fast_writer_parts(writer) if parts is None else parts
    if parts is None:
        for channel, log_time, publish_time, data in records:
            writer.add_message(channel, log_time, data, publish_time)
        return
    statistics, size, finalize = parts
    pack, head = _MESSAGE_HEAD.pack, _MESSAGE_HEAD.size
    chunk = None
    counts: dict[int, int] = {}
    first: int | None = None
    last: int | None = None
    for channel, log_time, publish_time, data in records:
        if chunk is None:  # at the start, and again after a chunk was closed
            chunk = writer._Writer__chunk_builder  # type: ignore[attr-defined]
            out, indices = chunk.record_writer, chunk.message_indices
            position = out.count
        if chunk.num_messages == 0:
            chunk.message_start_time = chunk.message_end_time = log_time
        elif log_time < chunk.message_start_time:
            chunk.message_start_time = log_time
        if log_time > chunk.message_end_time:
            chunk.message_end_time = log_time
        index = indices.get(channel)
        if index is None:
            index = indices[channel] = _PackedIndex(channel_id=channel, records=[])
        index.records.append((log_time, position))
        chunk.num_messages += 1
        out.write(pack(_MESSAGE_OPCODE, _MESSAGE_FIXED + len(data), channel, 0, log_time,
                       publish_time) + data)
        position += head + len(data)
        counts[channel] = counts.get(channel, 0) + 1
        first = log_time if first is None or log_time < first else first
        last = log_time if last is None or log_time > last else last
        if position > size:
            finalize()
            chunk = None
    if first is None or last is None:
        return
    if statistics.message_count == 0:
        statistics.message_start_time = first
    else:
        statistics.message_start_time = min(first, statistics.message_start_time)
    statistics.message_end_time = max(last, statistics.message_end_time)
    for channel, count in counts.items():
        statistics.channel_message_counts[channel] += count
        statistics.message_count += count


def append_messages(writer: Writer, channel: int, log_time: int, publish_time: int,
                    payloads: Sequence[bytes], parts=None) -> None:
    """:func:`append_records` of payloads of one channel with the same times."""
    append_records(writer, ((channel, log_time, publish_time, data) for data in payloads),
                   parts)


class BagWriter:
    """
    Write a run directory of rosbag2-compatible MCAP files.

    Parameters
    ----------
    directory : path-like
        The run directory to create; it must not exist already (nothing is overwritten).
        A path ending in ``.mcap`` writes that one file instead (no metadata.yaml, no
        split).
    compression : {"zstd", "lz4", "none"}
        Chunk compression.
    chunk_size : int
        Largest uncompressed chunk [bytes].
    flush_interval : float
        Longest time [s] between flushes (chunk closed, written and fsync'd); 0 flushes
        only when a chunk is full.
    split_size : int
        Start a new file after this many bytes [bytes]; 0: no split by size.
    split_duration : float
        Start a new file after this much log time [s]; 0: no split by duration.
    custom_data : dict of str, optional
        rosbag2 ``custom_data`` (strings).
    file_name : str, optional
        Stem of the files (default: the directory's name); files are <stem>_<k>.mcap.
    clock : callable, optional
        Monotonic seconds, for the flush interval (tests inject one).

    Raises
    ------
    BagWriteError
        When the directory exists or cannot be created.
    """

    def __init__(self, directory: str | os.PathLike, *, compression: str = "zstd",
                 chunk_size: int = 1 << 20, flush_interval: float = 1.0,
                 split_size: int = 0, split_duration: float = 0.0,
                 custom_data: dict | None = None, file_name: str | None = None,
                 clock=time.monotonic) -> None:
        if compression not in COMPRESSION:
            raise BagError(f"compression {compression!r}: allowed {', '.join(COMPRESSION)}")
        if chunk_size < 1024:
            raise BagError(f"chunk size {chunk_size} bytes: at least 1024 allowed")
        for name, value in (("flush interval", flush_interval),
                            ("split duration", split_duration), ("split size", split_size)):
            if not (value >= 0 and value < float("inf")):
                raise BagError(f"{name} {value}: must be a finite number >= 0")
        path = Path(directory)
        self.single = path.name if path.suffix == ".mcap" else None
        self.directory = path.parent if self.single else path
        if self.single and (split_size or split_duration):
            raise BagError(f"{path}: a single .mcap file cannot be split; give a directory")
        if path.exists():
            raise BagWriteError(f"{path} exists already; choose a new name (nothing is "
                                f"overwritten)")
        try:
            self.directory.mkdir(parents=True, exist_ok=bool(self.single))
        except OSError as exc:
            raise BagWriteError(f"cannot create {self.directory}: {exc.strerror}") from None
        self.compression = compression
        self.chunk_size = int(chunk_size)
        self.flush_interval = float(flush_interval)
        self.split_size = int(split_size)
        self.split_duration_ns = int(round(split_duration * 1e9))
        self.custom_data = {"chunk_compression": compression,
                            **{str(k): str(v) for k, v in (custom_data or {}).items()}}
        self.stem = file_name or self.directory.name
        # the name a single file's own metadata gives it (it may be renamed into place)
        self._single_name = file_name or self.single
        self._clock = clock
        self.topics: dict[str, TopicInfo] = {}
        self._schemas: dict[str, int] = {}
        self._schema_texts: dict[str, str] = {}
        self._channels: dict[str, int] = {}
        self.files: list[_FileInfo] = []
        self._stream: IO[bytes] | None = None
        self._writer: Writer | None = None
        self._parts: tuple | None = None  # (writer, its _fast_writer_parts)
        self._last_flush = clock()
        self.closed = False
        self.failed: str | None = None
        self._open_file()

    # -- files ------------------------------------------------------------------------------
    def _write_metadata(self) -> None:
        if self._writer is not None:
            self._writer.add_metadata("rosbag2", self._serialized())

    def _open_file(self) -> None:
        info = _FileInfo(self._single_name if self._single_name is not None else
                         f"{self.stem}_{len(self.files)}.mcap")
        try:
            self._stream = open(self.directory / (self.single or info.path), "xb")
            self._writer = Writer(self._stream, chunk_size=self.chunk_size,
                                  compression=COMPRESSION[self.compression])
            self._writer.start(profile="ros2", library=LIBRARY)
        except OSError as exc:
            self._fail(exc)
        self.files.append(info)
        self._schemas, self._channels = {}, {}
        for topic in self.topics.values():
            self._register(topic)
        self._guard(self._write_metadata)
        self._guard(self._flush)

    def _serialized(self) -> dict[str, str]:
        meta = bag_metadata(list(self.topics.values()), self.files, self.custom_data)
        return {"serialized_metadata": _dump(meta)}

    def _finish_file(self) -> None:
        writer, stream = self._writer, self._stream
        self._writer, self._stream = None, None
        if writer is None or stream is None:
            return
        try:
            writer.add_metadata("rosbag2", self._serialized())
            writer.finish()
            stream.flush()
            os.fsync(stream.fileno())
        finally:
            stream.close()

    def _register(self, topic: TopicInfo) -> None:
        assert self._writer is not None
        if topic.type not in self._schemas:
            self._schemas[topic.type] = self._writer.register_schema(
                name=topic.type, encoding="ros2msg",
                data=self._schema_texts[topic.type].encode("utf-8"))
        self._channels[topic.name] = self._writer.register_channel(
            topic=topic.name, message_encoding=topic.serialization_format,
            schema_id=self._schemas[topic.type],
            metadata={"offered_qos_profiles": topic.offered_qos_profiles,
                      "topic_type_hash": topic.type_description_hash})

    def _fail(self, exc: OSError) -> None:
        self.failed = f"{exc.strerror or exc} ({self.directory})"
        try:
            if self._stream is not None:
                self._stream.close()
        except OSError:
            pass
        self._writer, self._stream = None, None
        raise BagWriteError(f"recording stopped: {self.failed}") from None

    def _guard(self, action):
        if self.failed:
            raise BagWriteError(f"recording stopped: {self.failed}")
        try:
            return action()
        except OSError as exc:
            self._fail(exc)

    def _flush(self) -> None:
        assert self._writer is not None and self._stream is not None
        self._writer.flush()
        os.fsync(self._stream.fileno())
        self._last_flush = self._clock()

    # -- public -----------------------------------------------------------------------------
    def add_topic(self, name: str, type_name: str, qos: Sequence[QosProfile] | str = (),
                  type_description_hash: str | None = None, schema: str | None = None,
                  serialization_format: str = "cdr") -> None:
        """
        Register a topic (absolute name, ``pkg/msg/Type``, the publishers' QoS).

        ``type_description_hash`` and ``schema`` (ros2msg text) default to the installed
        definition of the type; give them to copy a topic from another file.

        Raises
        ------
        BagError
            For a type whose definition is not installed.
        """
        if name in self.topics:
            return
        offered = qos if isinstance(qos, str) else qos_yaml(list(qos))
        try:
            text_hash = (type_hash(type_name) if type_description_hash is None
                         else type_description_hash)
            text = schema_text(type_name) if schema is None else schema
        except MessageDefinitionError as exc:
            raise BagError(str(exc)) from None
        self._schema_texts.setdefault(type_name, text)
        topic = TopicInfo(name, type_name, offered, text_hash, serialization_format)
        self.topics[name] = topic
        self._guard(lambda: self._register(topic))

    def write(self, topic: str, data: bytes, log_time: int, publish_time: int | None = None
              ) -> None:
        """
        Append one message (CDR payload) to ``topic`` [times in ns since the epoch].

        Raises
        ------
        BagWriteError
            When the disk refuses the data; the writer is then closed.
        KeyError
            For a topic not added.
        """
        info = self.topics[topic]
        current = self.files[-1]
        if self._split_due(current, log_time):
            self._guard(self._finish_file)
            self._open_file()
            current = self.files[-1]
        writer = self._writer
        if writer is None:
            raise BagWriteError(f"recording stopped: {self.failed or 'closed'}")
        try:
            writer.add_message(self._channels[topic], log_time, data,
                               log_time if publish_time is None else publish_time)
        except OSError as exc:
            self._fail(exc)
        self._written(info, current, 1, log_time)

    def _written(self, info: TopicInfo, current: _FileInfo, count: int, log_time: int
                 ) -> None:
        """Count ``count`` messages of one topic at ``log_time``; flush when it is due."""
        info.message_count += count
        current.count += count
        if current.start_ns is None or log_time < current.start_ns:
            current.start_ns = log_time
        if current.end_ns is None or log_time > current.end_ns:
            current.end_ns = log_time
        if self.flush_interval and self._clock() - self._last_flush >= self.flush_interval:
            self._guard(self._flush)

    def write_many(self, topic: str, payloads: Sequence[bytes], log_time: int,
                   publish_time: int | None = None) -> None:
        """
        :meth:`write` of several messages of one topic with the same times, at once.

        The same file as writing them one by one (:func:`append_messages`); a writer
        that splits files takes them one by one, so that every split falls where it
        would.
        """
        if self.split_size or self.split_duration_ns:
            for data in payloads:
                self.write(topic, data, log_time, publish_time)
            return
        if not payloads:
            return
        info = self.topics[topic]
        current = self.files[-1]
        writer = self._writer
        if writer is None:
            raise BagWriteError(f"recording stopped: {self.failed or 'closed'}")
        try:
            if self._parts is None or self._parts[0] is not writer:
                self._parts = (writer, _fast_writer_parts(writer))
            append_messages(writer, self._channels[topic], log_time,
                            log_time if publish_time is None else publish_time, payloads,
                            self._parts[1])
        except OSError as exc:
            self._fail(exc)
        self._written(info, current, len(payloads), log_time)

    def write_interleaved(self, streams: list[tuple[str, list[bytes]]], log_times: list[int]
                          ) -> None:
        """
        Write the offline fast path, straight into the mcap writer.

        Sample k of every stream at ``log_times[k]`` (also the publish time), topic
        after topic.  Only for a
        writer without splitting or a flush interval.
        """
        if self.split_size or self.split_duration_ns or self.flush_interval:
            raise BagError("write_interleaved needs a writer without split or flush interval")
        writer = self._writer
        if writer is None:
            raise BagWriteError(f"recording stopped: {self.failed or 'closed'}")
        ids = [(self._channels[topic], payloads) for topic, payloads in streams]
        if self._parts is None or self._parts[0] is not writer:
            self._parts = (writer, _fast_writer_parts(writer))
        try:
            append_records(writer, ((channel, t, t, payloads[k])
                                    for k, t in enumerate(log_times)
                                    for channel, payloads in ids), self._parts[1])
        except OSError as exc:
            self._fail(exc)
        if not log_times:
            return
        current = self.files[-1]
        for topic, _ in streams:
            self.topics[topic].message_count += len(log_times)
        current.count += len(log_times) * len(streams)
        first, last = min(log_times), max(log_times)
        current.start_ns = first if current.start_ns is None else min(current.start_ns, first)
        current.end_ns = last if current.end_ns is None else max(current.end_ns, last)

    def _split_due(self, current: _FileInfo, log_time: int) -> bool:
        if not current.count:
            return False
        if self.split_duration_ns and current.start_ns is not None and \
                log_time - current.start_ns >= self.split_duration_ns:
            return True
        return bool(self.split_size and self._stream is not None
                    and self._stream.tell() >= self.split_size)

    def flush(self) -> None:
        """Close the open chunk, write it and fsync now."""
        if self._writer is not None:
            self._guard(self._flush)

    def close(self) -> None:
        """Finish the open file (summary, indexes, final metadata) and write metadata.yaml."""
        if self.closed:
            return
        self.closed = True
        error = None
        if self._writer is not None:
            try:
                self._finish_file()
            except OSError as exc:
                error = exc
                self.failed = f"{exc.strerror or exc} ({self.directory})"
        if not self.single:
            try:
                self.write_metadata_yaml()
            except OSError as exc:
                error = error or exc
        if error is not None:
            raise BagWriteError(f"finishing the recording failed: {error}") from None

    @property
    def paths(self) -> list[Path]:
        """The files written so far."""
        if self.single:
            return [self.directory / self.single]
        return [self.directory / f.path for f in self.files]

    def write_metadata_yaml(self) -> None:
        """metadata.yaml of the run directory (rosbag2_bagfile_information wrapper)."""
        meta = bag_metadata(list(self.topics.values()), self.files, self.custom_data)
        _write_atomic(self.directory / "metadata.yaml",
                      _dump({"rosbag2_bagfile_information": meta}))

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# -- reading ----------------------------------------------------------------------------------
class BagMessage(NamedTuple):
    """One message: topic, type, log time and publish time [ns], CDR payload."""

    topic: str
    type: str
    log_time: int
    publish_time: int
    data: bytes


@dataclass
class BagContents:
    """What :func:`read_bag` found: topics (with QoS and hashes), messages, skips."""

    topics: dict[str, TopicInfo] = field(default_factory=dict)
    messages: list[BagMessage] = field(default_factory=list)
    schemas: dict[str, str] = field(default_factory=dict)
    metadata: dict | None = None
    skipped: int = 0
    problems: list[str] = field(default_factory=list)
    complete: bool = True

    def by_topic(self, topic: str) -> list[BagMessage]:
        """The messages of one topic in log-time order."""
        return [m for m in self.messages if m.topic == topic]


def bag_files(path: str | os.PathLike) -> list[Path]:
    """
    The MCAP files of a run directory (by metadata.yaml, else *.mcap) or of one file.

    Raises
    ------
    BagError
        For a missing path, a directory without MCAP files or a metadata.yaml that is
        not rosbag2 bag information.
    """
    path = Path(path)
    if path.is_dir():
        meta = path / "metadata.yaml"
        if meta.is_file():
            try:
                info = yaml.safe_load(meta.read_text(encoding="utf-8"))
                rel = info["rosbag2_bagfile_information"]["relative_file_paths"]
                files = [path / str(r) for r in rel]
            except (yaml.YAMLError, KeyError, TypeError, UnicodeDecodeError):
                raise BagError(f"{meta}: not rosbag2 bag information "
                               f"(rosbag2_bagfile_information.relative_file_paths)") from None
            missing = [str(f) for f in files if not f.is_file()]
            if missing:
                raise BagError(f"{meta} lists {missing[0]}, which does not exist")
            return files
        files = sorted(path.glob("*.mcap"))
        if not files:
            raise BagError(f"{path}: no .mcap files and no metadata.yaml")
        return files
    if not path.exists():
        raise BagError(f"{path}: no such file or directory")
    return [path]


def _check_magic(path: Path) -> None:
    try:
        with open(path, "rb") as fh:
            head = fh.read(len(_MAGIC))
    except OSError as exc:
        raise BagError(f"cannot read {path}: {exc.strerror}") from None
    if head != _MAGIC:
        raise BagError(f"{path}: not an MCAP file (it does not start with the MCAP magic "
                       f"bytes)")


def _summary(fh) -> tuple:
    """(summary, metadata records) of an open file, or (None, []) when it has none."""
    try:
        reader = make_reader(fh)
        summary = reader.get_summary()
        return summary, (list(reader.iter_metadata()) if summary is not None else [])
    except _READ_ERRORS:
        return None, []


_CHUNK_HEAD = struct.Struct("<BQQQQI")   # opcode, length, start, end, uncompressed size, crc


def _message_chunk(raw: bytes) -> list | None:
    """
    The Message records of a chunk record that holds nothing else, or None.

    Parsed at the fixed offsets of the MCAP specification (struct, one call a message),
    decompressed by the same libraries mcap uses and CRC checked as mcap does; 2.7 times
    faster than mcap's StreamReader, which reads field by field from a stream (a chunk
    of 4,363 messages, lz4: 21 against 58 ms here).
    None - a chunk with schemas or channels (the first ones), another record, an
    unknown compression, a wrong CRC, a record running past the end - leaves the chunk
    to mcap's reader, which reads or refuses it with its own message.
    """
    try:
        opcode, _, _, _, size, crc = _CHUNK_HEAD.unpack_from(raw, 0)
        if opcode != Opcode.CHUNK:
            return None
        pos = _CHUNK_HEAD.size
        (name_length,) = struct.unpack_from("<I", raw, pos)
        compression = raw[pos + 4:pos + 4 + name_length]
        pos += 4 + name_length
        (data_length,) = struct.unpack_from("<Q", raw, pos)
        body = raw[pos + 8:pos + 8 + data_length]
        if len(body) != data_length:
            return None
        if compression == b"zstd":
            data = zstandard.decompress(body, size)
        elif compression == b"lz4":
            data = lz4.frame.decompress(body)
        elif compression == b"":
            data = body
        else:
            return None
        if crc != 0 and zlib.crc32(data) != crc:
            return None
        out, pos, end = [], 0, len(data)
        unpack, fixed = _MESSAGE_HEAD.unpack_from, _MESSAGE_HEAD.size
        while pos < end:
            opcode, length, channel, sequence, log_time, publish_time = unpack(data, pos)
            stop = pos + 9 + length
            if opcode != Opcode.MESSAGE or stop > end or length < _MESSAGE_FIXED:
                return None
            out.append(Message(channel_id=channel, sequence=sequence, log_time=log_time,
                               publish_time=publish_time, data=data[pos + fixed:stop]))
            pos = stop
        return out
    except _READ_ERRORS:
        return None


def _mcap_chunk_records(raw: bytes) -> list:
    """The schemas, channels and messages of a chunk record, read by mcap (may raise)."""
    records: list = []
    stream = StreamReader(io.BytesIO(raw), skip_magic=True, emit_chunks=False,
                          validate_crcs=True)
    try:
        for r in stream.records:
            if isinstance(r, (Schema, Channel, Message)):
                records.append(r)
    except EndOfFile:
        if not records:  # the slice ended before its chunk did
            raise
    return records


def _chunk_records(fh, index, path: Path, contents: BagContents) -> list:
    """The records of one chunk (CRC checked); a damaged chunk is skipped and counted."""
    fh.seek(index.chunk_start_offset)
    raw = fh.read(index.chunk_length)
    fast = _message_chunk(raw)
    if fast is not None:
        return fast
    try:
        return _mcap_chunk_records(raw)
    except _READ_ERRORS as exc:
        contents.skipped += 1
        contents.complete = False
        contents.problems.append(f"{path.name}: skipped the damaged chunk at byte "
                                 f"{index.chunk_start_offset} ({type(exc).__name__}: {exc})")
        return []


def _records(path: Path, contents: BagContents) -> Iterator:
    """Records of a file: chunk by chunk when it has a summary, else streamed to the end."""
    _check_magic(path)
    with open(path, "rb") as fh:
        summary, metadata = _summary(fh)
        if summary is not None and summary.chunk_indexes:
            yield from summary.schemas.values()
            yield from summary.channels.values()
            yield from metadata
            # File order: each writer here appends in arrival (time) order, so the chunks
            # and the messages in them are in log-time order per topic.
            for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
                records = _chunk_records(fh, index, path, contents)
                yield from (r for r in records if not isinstance(r, Message))
                yield from sorted((r for r in records if isinstance(r, Message)),
                                  key=lambda m: m.log_time)
            return
        fh.seek(0)
        contents.complete = False
        stream = StreamReader(fh, skip_magic=False, emit_chunks=False, validate_crcs=True)
        try:
            for record in stream.records:
                yield record
        except _READ_ERRORS as exc:
            contents.problems.append(f"{path.name}: stopped at a damaged or unfinished "
                                     f"record ({type(exc).__name__}: {exc})")


def _topic_info(channel: Channel, type_name: str) -> TopicInfo:
    """A topic as a channel record describes it (its count starts at 0)."""
    return TopicInfo(channel.topic, type_name,
                     channel.metadata.get("offered_qos_profiles", ""),
                     channel.metadata.get("topic_type_hash", ""), channel.message_encoding)


def _take_metadata(record: Metadata, contents: BagContents, file: Path) -> None:
    """Keep the bag information of a ``rosbag2`` metadata record (the last one wins)."""
    if record.name != "rosbag2":
        return
    try:
        contents.metadata = yaml.safe_load(record.metadata.get("serialized_metadata", ""))
    except yaml.YAMLError:
        contents.problems.append(f"{file.name}: unreadable rosbag2 metadata")


def iter_bag(path: str | os.PathLike, contents: BagContents | None = None,
             progress=None) -> Iterator[BagMessage]:
    """
    Yield every readable message of a file or run directory, in each file's order.

    Schemas, channels and the ``rosbag2`` metadata go into ``contents``; a message on an
    unknown channel is skipped and counted.  ``progress(n)`` is called every 10,000
    messages (a progress bar's update).
    """
    contents = BagContents() if contents is None else contents
    done = 0
    for file in bag_files(path):
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        for record in _records(file, contents):
            if isinstance(record, Schema):
                schemas[record.id] = record
                contents.schemas.setdefault(record.name, record.data.decode("utf-8",
                                                                            "replace"))
            elif isinstance(record, Channel):
                channels[record.id] = record
                schema = schemas.get(record.schema_id)
                type_name = schema.name if schema is not None else ""
                if record.topic not in contents.topics:
                    contents.topics[record.topic] = _topic_info(record, type_name)
            elif isinstance(record, Metadata):
                _take_metadata(record, contents, file)
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                if channel is None:
                    contents.skipped += 1
                    continue
                info = contents.topics[channel.topic]
                info.message_count += 1
                done += 1
                if progress is not None and done % 10_000 == 0:
                    progress(10_000)
                yield BagMessage(channel.topic, info.type, record.log_time,
                                 record.publish_time, bytes(record.data))


def scan_bag(path: str | os.PathLike) -> BagContents:
    """
    Topics (with message counts), schemas and metadata of a log.

    The messages are not read where the files have a summary; a file without one is
    streamed.
    """
    contents = BagContents()
    for file in bag_files(path):
        _check_magic(file)
        with open(file, "rb") as fh:
            summary, metadata = _summary(fh)
        if summary is None or summary.statistics is None:
            for _ in iter_bag(file, contents):
                pass
            continue
        counts = summary.statistics.channel_message_counts
        for schema in summary.schemas.values():
            contents.schemas.setdefault(schema.name, schema.data.decode("utf-8", "replace"))
        for channel in summary.channels.values():
            schema = summary.schemas.get(channel.schema_id)
            info = contents.topics.setdefault(
                channel.topic, _topic_info(channel, schema.name if schema else ""))
            info.message_count += counts.get(channel.id, 0)
        for meta in metadata:
            _take_metadata(meta, contents, file)
    return contents


def read_bag(path: str | os.PathLike, progress=None) -> BagContents:
    """Read a whole file or run directory into memory (see :func:`iter_bag`)."""
    contents = BagContents()
    contents.messages = list(iter_bag(path, contents, progress))
    return contents


def recover(source: str | os.PathLike, output: str | os.PathLike, *,
            compression: str = "zstd") -> BagContents:
    """
    Rewrite a damaged or unfinished MCAP file (or run directory) into a complete one.

    Every message up to the first damaged record is kept; schemas, channels and their
    QoS metadata are kept; the summary, indexes, statistics, ``rosbag2`` metadata and
    metadata.yaml are written anew.  ``output`` is a new run directory; the source is
    only read.

    Returns the contents found (with ``problems`` saying where reading stopped).

    Raises
    ------
    BagError
        For a source that is not MCAP, or an output that exists.
    """
    out = Path(output)
    src_files = [f.resolve() for f in bag_files(source)]
    if out.resolve() in src_files or out.exists():
        raise BagError(f"{out} exists already; recover writes a new run directory")
    contents = BagContents()
    messages = list(iter_bag(source, contents))
    messages.sort(key=lambda m: m.log_time)
    if not contents.topics:
        reason = contents.problems[0] if contents.problems else "no records"
        raise BagError(f"{source}: nothing to recover, no channel before the damage "
                       f"({reason})")
    writer = BagWriter(out, compression=compression, flush_interval=0.0,
                       custom_data={"recovered_from": str(Path(source))})
    try:
        for info in contents.topics.values():
            if info.type in contents.schemas:
                writer.add_topic(info.name, info.type, info.offered_qos_profiles,
                                 info.type_description_hash, contents.schemas[info.type],
                                 info.serialization_format)
        for m in messages:
            if m.topic in writer.topics:
                writer.write(m.topic, m.data, m.log_time, m.publish_time)
            else:
                contents.skipped += 1
    finally:
        writer.close()
    return contents

