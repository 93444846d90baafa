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
Recording of a live run: which topics, where, and what happens when the disk fails.

:class:`Recorder` is the monitor node's recording logic without ROS: the node hands it
each received payload (from a ``raw=True`` subscription, so nothing is decoded or
re-encoded) with its receive and send times; the recorder registers a topic on its
first message (so /clock appears only when someone publishes it), writes through
:class:`building_vibration.bag.BagWriter`, flushes at the flush interval even when no
message arrives (:meth:`tick`), and on a write fault stops recording - keeping what
was flushed readable - and reports the fault in :attr:`error` instead of raising.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from building_vibration.bag import COMPRESSION, BagError, BagWriteError, BagWriter
from building_vibration.msgdefs import QosProfile
from building_vibration.runlog import default_run_dir
from building_vibration.summaries import RecordingSummary
from building_vibration.topics import RECORDED_BY_DEFAULT, TOPICS

__all__ = ["RecorderSettings", "Recorder", "Recording"]


@dataclass(frozen=True)
class RecorderSettings:
    """
    What and how to record.

    directory : the parent directory of the run directory
    name : run directory name ('' : building_vibration_<date-time>)
    topics : topic names (relative names are resolved in the node's namespace)
    compression : zstd, lz4 or none
    chunk_size : largest chunk [bytes]
    flush_interval : longest time between flushes to disk [s] (what a SIGKILL may lose)
    split_size : new file after this many bytes (0: never)
    split_duration : new file after this many seconds of log time (0: never)
    """

    directory: str = "."
    name: str = ""
    topics: tuple[str, ...] = RECORDED_BY_DEFAULT
    compression: str = "zstd"
    chunk_size: int = 1 << 20
    flush_interval: float = 1.0
    split_size: int = 0
    split_duration: float = 0.0

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> RecorderSettings | None:
        """
        The settings of the monitor's ``record_*`` parameters (None: ``record`` false).

        Raises ValueError naming the parameter that is not allowed.
        """
        if not values["record"]:
            return None
        topics = list(values["record_topics"])
        unknown = [t for t in topics if t not in TOPICS]
        if unknown:
            raise ValueError(f"record_topics: unknown topic {unknown[0]!r} (allowed: "
                             f"{', '.join(TOPICS)})")
        settings = cls(values["record_directory"] or ".", values["record_name"],
                       tuple(topics), values["record_compression"],
                       values["record_chunk_size"], values["record_flush_interval"],
                       int(values["record_split_size_mb"] * 1e6),
                       values["record_split_duration"])
        settings.check()
        return settings

    def check(self) -> None:
        """Raise ValueError naming the setting that is not allowed."""
        if self.compression not in COMPRESSION:
            raise ValueError(f"record_compression = {self.compression!r}: allowed "
                             f"{', '.join(COMPRESSION)}")
        if not 1024 <= self.chunk_size <= 1 << 30:
            raise ValueError(f"record_chunk_size = {self.chunk_size}: allowed 1024 to "
                             f"{1 << 30} bytes")
        if not 0.01 <= self.flush_interval <= 3600:
            raise ValueError(f"record_flush_interval = {self.flush_interval}: allowed 0.01 "
                             f"to 3600 s")
        if self.name and (os.sep in self.name or self.name in (".", "..")):
            raise ValueError(f"record_name = {self.name!r}: a plain directory name, not a "
                             f"path")
        if not self.topics:
            raise ValueError("record_topics is empty: name at least one topic")


class Recorder:
    """
    Record payloads into a run directory; never raises on a write fault.

    Parameters
    ----------
    settings : RecorderSettings
    namespace : str
        The node's namespace, for relative topic names.
    qos_lookup : callable, optional
        topic -> list of QosProfile offered by its publishers (the graph); the topic
        catalogue's QoS when it returns nothing.

    Raises
    ------
    BagError
        When the run directory cannot be created (at start, so the node can refuse).
    """

    def __init__(self, settings: RecorderSettings, namespace: str = "/",
                 qos_lookup: Callable[[str], list[QosProfile]] | None = None) -> None:
        settings.check()
        self.settings = settings
        parent = Path(settings.directory)
        self.path = (parent / settings.name if settings.name else
                     Path(default_run_dir(parent)))
        self.writer = BagWriter(self.path, compression=settings.compression,
                                chunk_size=settings.chunk_size,
                                flush_interval=settings.flush_interval,
                                split_size=settings.split_size,
                                split_duration=settings.split_duration)
        self.namespace = namespace
        self._qos_lookup: Callable[[str], list[QosProfile]] = qos_lookup or (lambda topic: [])
        self.error: str | None = None
        self.written = 0
        self.dropped = 0

    def _add_topic(self, topic: str, type_name: str) -> None:
        offered: list[QosProfile] = list(self._qos_lookup(topic))
        if not offered:
            key = topic.lstrip("/") if topic.lstrip("/") in TOPICS else topic
            offered = [TOPICS[key].qos] if key in TOPICS else []
        self.writer.add_topic(topic, type_name, offered)

    def write(self, topic: str, type_name: str, data: bytes, log_time: int,
              publish_time: int) -> bool:
        """Record one payload (absolute topic name); False once recording has stopped."""
        return self.write_many(topic, type_name, (data,), log_time, publish_time)

    def write_many(self, topic: str, type_name: str, payloads: Sequence[bytes],
                   log_time: int, publish_time: int) -> bool:
        """:meth:`write` of several payloads of one topic with the same times, at once."""
        if self.error is not None:
            self.dropped += len(payloads)
            return False
        try:
            if topic not in self.writer.topics:
                self._add_topic(topic, type_name)
            self.writer.write_many(topic, payloads, log_time, publish_time)
        except (BagError, OSError) as exc:
            self._stop(exc)
            self.dropped += len(payloads)
            return False
        self.written += len(payloads)
        return True

    def tick(self) -> None:
        """Flush what arrived since the last flush (called at the flush interval)."""
        if self.error is None:
            try:
                self.writer.flush()
            except (BagError, OSError) as exc:
                self._stop(exc)

    def _stop(self, exc: Exception) -> None:
        self.error = str(exc)
        if isinstance(exc, (BagWriteError, OSError)):
            try:
                self.writer.write_metadata_yaml()
            except OSError:
                pass

    def counts(self) -> dict[str, int]:
        """Messages recorded per topic."""
        return {name: t.message_count for name, t in self.writer.topics.items()}

    def summary(self) -> RecordingSummary:
        """Where, how many messages, how many not recorded, and any error."""
        return {"path": str(self.path), "error": self.error, "messages": self.written,
                "not_recorded": self.dropped, "topics": self.counts()}

    def close(self) -> None:
        """Finish the files and metadata; a fault is kept in :attr:`error`."""
        try:
            if self.error is None:
                self.writer.close()
            else:
                self.writer.closed = True
        except (BagError, OSError) as exc:
            self.error = self.error or str(exc)


class Recording:
    """
    The monitor's recording and its faults, as the node reports them.

    Parameters
    ----------
    settings : RecorderSettings or None
        None: the run is not recorded.
    namespace : str
        The node's namespace (topic names are recorded absolute).
    offered_qos : callable
        Topic -> the QoS its publishers offer (for the recorded metadata).
    log_error : callable
        Where an error is said once (the node's logger).

    Raises
    ------
    ValueError
        For settings the recorder refuses (a bad topic list, a bad directory name).
        A directory or disk that refuses the files is not an error here: the node
        monitors without recording and says so (:attr:`error`).
    """

    def __init__(self, settings: RecorderSettings | None, namespace: str,
                 offered_qos: Callable[[str], list[QosProfile]],
                 log_error: Callable[[str], None]) -> None:
        self.recorder: Recorder | None = None
        self.start_error: str | None = None
        self._log_error = log_error
        self._reported = False
        if settings is None:
            return
        try:
            self.recorder = Recorder(settings, namespace, offered_qos)
        except BagWriteError as exc:
            self.start_error = f"recording not started: {exc}"
            log_error(self.start_error)
        except (BagError, ValueError) as exc:
            raise ValueError(f"recording: {exc}") from None

    @property
    def topics(self) -> tuple[str, ...]:
        """The topics recorded (none when not recording)."""
        return self.recorder.settings.topics if self.recorder is not None else ()

    def status(self) -> tuple[str | None, dict[str, Any]]:
        """An error to report (None: none) and the recording's diagnostic values."""
        rec = self.recorder
        if rec is None:
            return self.start_error, {}
        values = {"recording": str(rec.path), "messages_recorded": rec.written,
                  "messages_not_recorded": rec.dropped}
        if rec.error is None:
            return None, values
        message = f"recording stopped: {rec.error}"
        if not self._reported:
            self._log_error(message)
            self._reported = True
        return message, values

    def summary(self) -> RecordingSummary | None:
        """The summary's ``recording`` entry (None: not recorded, nothing failed)."""
        if self.recorder is not None:
            return self.recorder.summary()
        if self.start_error is not None:
            return {"path": None, "error": self.start_error, "messages": 0,
                    "not_recorded": 0, "topics": {}}
        return None

    def close(self, log_info: Callable[[str], None]) -> None:
        """Finish the files and say what was recorded (or what went wrong)."""
        rec = self.recorder
        if rec is None:
            return
        rec.close()
        if rec.error:
            self._log_error(f"recording: {rec.error}")
        else:
            log_info(f"recorded {rec.written} messages to {rec.path}")
