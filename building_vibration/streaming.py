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
The excitation stream of a live run, without ROS: samples block by block, paced.

- :class:`SampleSource`: the samples - a replayed input record, or an
  :class:`~building_vibration.excitation.Excitation` whose wind is generated ahead by a
  thread into a bounded queue (the wind field computes in bursts; the queue covers
  them) while the ground motion is drawn on demand.  Live changes (earthquake on/off, a
  new mean wind speed) are requested from any thread and applied at the next block.
- :class:`Pacer`: hands sample k to a callback at ``start + k * period`` of wall time,
  counting overruns (a sample later than one period) and the worst lateness.

The excitation node publishes what the pacer hands it; the tests drive both directly.
"""

from __future__ import annotations

import dataclasses
import math
import os
import queue
import threading
import time
from typing import Callable, Iterator

import numpy as np
from numpy.typing import NDArray

from building_vibration.errors import BuildingVibrationError
from building_vibration.excitation import Excitation, Scenario
from building_vibration.records import RecordError, read_input_csv
from building_vibration.summaries import ExcitationSummary
from building_vibration.topics import EXCITATION_CHANNELS

__all__ = ["SampleSource", "Pacer", "InputWatch", "use_fifo", "WIND_CHUNK_S", "STREAM_STARTED",
           "duplicate_publishers", "fine_timer_slack", "TIMER_SLACK_NS", "stream_summary",
           "stream_health", "prefetch_horizon", "PREFETCH_MAX_S", "paced", "build_source",
           "SourceError", "ClockTicks", "CLOCK_HZ", "ReaderCount", "READER_RECHECK_S"]

WIND_CHUNK_S = 0.5  # s of wind generated per producer step
#: the most wind generated ahead [simulated s] (memory: 48 MB at 5 kHz)
PREFETCH_MAX_S = 600.0
#: what the excitation node logs at its first sample (the runner's deadline starts there)
STREAM_STARTED = "stream started"
#: the most /clock messages per wall second off real time (ros2 bag play --clock uses 40):
#: enough for the nodes' timers, and every reader of /clock pays rclpy's ~150 us a message
CLOCK_HZ = 100.0


class SourceError(BuildingVibrationError):
    """A run's samples cannot be made as asked (one line naming the parameter)."""


class SampleSource:
    """
    The samples of a run: (n, 8) blocks [Uz, Uz', Uy, Uy', W, M_W, Uz'', Uy''] (SI).

    Parameters
    ----------
    rate : float
        Sample rate [Hz].
    excitation : Excitation, optional
        The stochastic (or recorded-ground) excitation; its wind is produced ahead.
    replay : (N, 6) ndarray, optional
        A recorded input sequence instead (blocks of 6 columns, no ground
        accelerations); exactly one of ``excitation`` and ``replay``.
    prefetch : float
        Wind generated ahead [s].
    log : callable, optional
        Receives a line for each live change applied.
    """

    def __init__(self, rate: float, excitation: Excitation | None = None,
                 replay: NDArray[np.float64] | None = None, prefetch: float = 10.0,
                 log: Callable[[str], None] | None = None) -> None:
        if (excitation is None) == (replay is None):
            raise ValueError("give exactly one of excitation and replay")
        self.rate, self.excitation, self.replay = float(rate), excitation, replay
        self.channels = list(EXCITATION_CHANNELS[:6] if replay is not None
                             else EXCITATION_CHANNELS)
        self._log = log or (lambda line: None)
        self._has_wind = excitation is not None and excitation.scenario.wind is not None
        self._queue: queue.Queue = queue.Queue(
            maxsize=max(2, int(math.ceil(prefetch / WIND_CHUNK_S))))
        self._wind = np.zeros((0, 2))
        self._k = 0
        self._stop = threading.Event()
        self._pending_quake: bool | None = None
        self._pending_speed: float | None = None
        self._thread: threading.Thread | None = None

    @property
    def length(self) -> int | None:
        """Samples a replay holds (None: unbounded)."""
        return None if self.replay is None else len(self.replay)

    def start(self) -> None:
        """Start producing wind ahead (nothing to do for a replay or without wind)."""
        if self._has_wind and self._thread is None:
            self._thread = threading.Thread(target=self._produce, daemon=True)
            self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        """Stop the producer; :meth:`block` returns None from then on."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=timeout)

    @property
    def ready(self) -> bool:
        """Whether the wind is generated a full prefetch ahead (always, without wind)."""
        return not self._has_wind or self._queue.full()

    @property
    def prefetched_s(self) -> float:
        """Wind generated ahead [s]."""
        return self._queue.qsize() * WIND_CHUNK_S

    def change_problem(self, name: str, value) -> str | None:
        """Why a live change of ``earthquake`` or ``mean_wind_speed`` is refused (None: ok)."""
        if name == "earthquake":
            if self.excitation is None:
                return "replaying input_csv: the excitation is fixed"
            if value is True and not self.excitation.has_ground_motion:
                return "no ground motion is configured"
        elif name == "mean_wind_speed" and not self._has_wind:
            return "the wind is off or an input_csv is replayed"
        return None

    def request_earthquake(self, active: bool) -> None:
        """Switch the ground motion on or off at the next block."""
        self._pending_quake = bool(active)

    def request_mean_speed(self, speed: float) -> None:
        """Cross-fade to a new mean wind speed [m/s] (after the prefetch horizon)."""
        self._pending_speed = float(speed)

    def _produce(self) -> None:
        excitation = self.excitation
        assert excitation is not None and excitation.scenario.wind is not None
        wind = excitation.scenario.wind
        n = max(1, int(round(WIND_CHUNK_S * self.rate)))
        while not self._stop.is_set():
            if self._pending_speed is not None:
                speed, self._pending_speed = self._pending_speed, None
                excitation.change_wind(dataclasses.replace(wind, mean_speed=speed))
                self._log(f"mean wind speed -> {speed:g} m/s (cross-fading)")
            block = excitation.wind_block(n)
            while not self._stop.is_set():
                try:
                    self._queue.put(block, timeout=0.2)
                    break
                except queue.Full:
                    continue

    def block(self, n: int) -> NDArray[np.float64] | None:
        """The next n samples (fewer at the end of a replay); None once stopped."""
        if self.replay is not None:
            out = self.replay[self._k:self._k + n]
            self._k += len(out)
            return out
        excitation = self.excitation
        assert excitation is not None
        if self._pending_quake is not None:
            excitation.set_earthquake(self._pending_quake)
            self._pending_quake = None
        ground, acc = excitation.ground_block(n)
        while len(self._wind) < n:
            if not self._has_wind:
                self._wind = np.zeros((n, 2))
                break
            try:
                self._wind = np.concatenate([self._wind, self._queue.get(timeout=0.5)])
            except queue.Empty:
                if self._stop.is_set():
                    return None
        values = np.column_stack([ground, self._wind[:n], acc])
        self._wind = self._wind[n:]
        return values


#: give the processor to another thread if one is waiting (and the interpreter lock)
_yield: Callable[[], None] = getattr(os, "sched_yield", None) or (lambda: time.sleep(0))


class Pacer:
    """
    Hand samples to ``emit(k, row)`` at ``start + k * period`` of wall time.

    ``published``, ``overruns`` (samples later than one period) and ``max_lateness``
    [s] are updated as it goes (read them from any thread).  :meth:`origin` is the
    schedule's start as a pair of clock readings (wall ns, monotonic s) taken together:
    sample k is due at wall time ``origin_ns + k * period`` - what its stamp says.
    """

    def __init__(self, period: float, chunk: int) -> None:
        self.period, self.chunk = float(period), max(1, int(chunk))
        self.published = 0
        self.overruns = 0
        self.max_lateness = 0.0

    @staticmethod
    def origin(wall_ns: Callable[[], int] = time.time_ns) -> tuple[int, float]:
        """A schedule's start: (wall clock [ns], monotonic clock [s]) read together."""
        return int(wall_ns()), time.monotonic()

    def run(self, source: SampleSource, emit: Callable[[int, NDArray[np.float64]], None],
            stop: threading.Event, total: int | None = None, batch: int = 1,
            start: float | None = None, busy_wait: bool = False) -> bool:
        """
        Pace ``total`` samples (None: until stopped or a replay ends).

        ``emit(k, row)`` gets sample k when it is due, at monotonic time ``start`` (the
        second clock reading of :meth:`origin`; None: now) + k * period; with ``batch``
        > 1, ``emit(k, rows)`` gets samples k, k+1, ... (up to ``batch`` rows, 2-D) when
        the last of them is due (one sleep per group).  ``busy_wait``: wait by reading
        the clock, yielding the processor and the interpreter lock between readings,
        instead of sleeping - a whole core busy, but the processor never idles (on a
        virtual machine whose host is slow to wake an idle processor; docs/realtime.md).
        Returns True when every sample was handed over, False when stopped first.
        """
        start = time.monotonic() if start is None else float(start)
        k = 0
        size = max(self.chunk, batch) if batch > 1 else self.chunk
        size -= size % batch
        while not stop.is_set() and (total is None or k < total):
            n = size if total is None else min(size, total - k)
            values = source.block(n)
            if values is None:
                return False
            if len(values) == 0:
                return True  # a replay ended
            for i in range(0, len(values), batch):
                rows = values[i:i + batch]
                due = start + (k + len(rows) - 1) * self.period
                delay = due - time.monotonic()
                if delay > 0 and busy_wait:
                    while time.monotonic() < due:
                        _yield()  # lets the interpreter lock go, too
                elif delay > 0:
                    time.sleep(delay)
                else:
                    self.max_lateness = max(self.max_lateness, -delay)
                    if -delay > self.period:
                        self.overruns += 1
                emit(k, rows if batch > 1 else rows[0])
                self.published += len(rows)
                k += len(rows)
        return not stop.is_set()


#: the timer slack [ns] :func:`fine_timer_slack` asks for (Linux's default is 50,000)
TIMER_SLACK_NS = 1000


def fine_timer_slack(slack_ns: int = TIMER_SLACK_NS) -> bool:
    """
    Let the calling thread's sleeps end within ``slack_ns`` of when they are due (Linux).

    Linux may end a sleep up to the thread's timer slack late, 50 us by default, to
    group wake-ups; a pacer at 1 kHz woke 79-81 us late at the median, 27-34 us with
    1 us of slack (docs/realtime.md).  Returns whether it was set (False where
    prctl(PR_SET_TIMERSLACK) is not available; the pacing then works as before).
    """
    import ctypes
    import sys
    if not sys.platform.startswith("linux"):
        return False
    try:
        return ctypes.CDLL(None, use_errno=True).prctl(29, int(slack_ns), 0, 0, 0) == 0
    except (OSError, AttributeError):  # no libc symbol: not Linux after all
        return False


def use_fifo(priority: int) -> tuple[bool, str]:
    """
    Run the calling thread under SCHED_FIFO at ``priority`` (1-99), where the OS permits.

    Returns (done, one line saying so or why not); never raises for a refusal: real-time
    scheduling is an option (it protects the pacing and the stepping from other load),
    never a requirement.  The caller logs the line, as a warning when not done.
    """
    import os
    if not hasattr(os, "sched_setscheduler"):
        return False, "SCHED_FIFO is not available on this system; running with the " \
                      "normal scheduler"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
    except (PermissionError, OSError) as exc:
        return False, (f"SCHED_FIFO priority {priority} not permitted here "
                       f"({exc.strerror or exc}; needs CAP_SYS_NICE or an RLIMIT_RTPRIO of "
                       f"at least {priority}, e.g. 'ulimit -r {priority}'); running with "
                       f"the normal scheduler")
    return True, f"running under SCHED_FIFO priority {priority}"


class InputWatch:
    """
    When an input stream last delivered, and whether it has gone stale.

    ``seen()`` on each message; :meth:`problem` gives a one-line reason once the
    stream has been silent for more than ``timeout`` wall seconds (or has never
    delivered after ``timeout`` from the start), None while it flows.
    """

    def __init__(self, topic: str, timeout: float = 2.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.topic, self.timeout, self._clock = topic, float(timeout), clock
        self.started = clock()
        self.last: float | None = None

    def seen(self) -> None:
        """A message arrived now."""
        self.last = self._clock()

    def age(self) -> float:
        """Seconds since the last message (since the start before the first)."""
        return self._clock() - (self.started if self.last is None else self.last)

    def problem(self) -> str | None:
        """Why the input is stale, or None."""
        age = self.age()
        if age <= self.timeout:
            return None
        if self.last is None:
            return f"{self.topic}: no message received in {age:.1f} s"
        return f"{self.topic}: no message for {age:.1f} s (stale input)"


def duplicate_publishers(topic: str, count: int, what: str = "pipelines") -> str | None:
    """A one-line problem when more than one node publishes ``topic`` (None: one)."""
    if count <= 1:
        return None
    return (f"{topic}: {count} publishers on this domain (two {what} mixed? give each its "
            f"own ROS_DOMAIN_ID or namespace)")


def stream_summary(pacer: Pacer, rate: float, real_time_factor: float,
                   finished: bool) -> ExcitationSummary:
    """The excitation node's end-of-run summary (plain JSON types)."""
    return {"node": "excitation", "samples_published": pacer.published,
            "simulated_s": pacer.published / rate, "rate_hz": rate,
            "real_time_factor": real_time_factor, "overruns": pacer.overruns,
            "max_lateness_ms": 1e3 * pacer.max_lateness, "finished": finished}


def stream_health(pacer: Pacer, source: SampleSource, finished: bool,
                  readers: int, had_readers: bool) -> tuple[int, str, dict]:
    """
    Severity (0 OK, 1 WARN), message and values of the excitation's diagnostics.

    WARN for overruns, and when every subscriber has gone before the stream finished.
    """
    overruns = pacer.overruns  # read once: the pacer's thread may be counting
    level = 0 if overruns == 0 else 1
    message = "streaming" if not finished else "finished"
    if had_readers and readers == 0 and not finished:
        level, message = 1, "excitation: no subscriber left (stale output)"
    return level, message, {
        "samples_published": pacer.published, "overruns": overruns,
        "max_lateness_ms": 1e3 * pacer.max_lateness, "prefetched_s": source.prefetched_s,
        "finished": finished, "subscribers": readers}


def prefetch_horizon(wall_s: float, real_time_factor: float) -> float:
    """
    The wind to generate ahead [simulated s] to cover ``wall_s`` of wall time.

    A generator's bursts last wall time, while the queue drains at real_time_factor
    simulated seconds per wall second: at 75x, 10 s of simulated wind last 0.13 s.
    Capped at :data:`PREFETCH_MAX_S`.
    """
    return min(wall_s * real_time_factor, PREFETCH_MAX_S)


#: how long a publisher's subscriber count is taken as known [s]: a reader that joins
#: gets its first per-sample message at most this much later
READER_RECHECK_S = 0.1


class ReaderCount:
    """
    A publisher's subscriber count, asked of it at most every ``period`` seconds.

    rclpy's ``get_subscription_count`` costs about 10 us a call here; asked for every
    sample of every per-sample topic it was 7 % of a core at 1 kHz.  ``publisher`` is
    anything with ``get_subscription_count()``.
    """

    def __init__(self, publisher, period: float = READER_RECHECK_S,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.publisher, self.period, self._clock = publisher, float(period), clock
        self._count = 0
        self._next = -math.inf

    def __call__(self) -> int:
        now = self._clock()
        if now >= self._next:
            self._count = self.publisher.get_subscription_count()
            self._next = now + self.period
        return self._count


class ClockTicks:
    """Which groups of samples carry a /clock message: at most ``hz`` per wall second."""

    def __init__(self, rate: float, real_time_factor: float, hz: float = CLOCK_HZ) -> None:
        self.every = max(1, int(round(rate * real_time_factor / hz)))

    def due(self, k: int, n: int = 1) -> bool:
        """True when samples k .. k + n - 1 include a multiple of :attr:`every`."""
        return (k + n - 1) // self.every >= -(-k // self.every)


def paced(rate: float, stop: threading.Event, total: int | None = None) -> Iterator[int]:
    """
    Yield k = 0, 1, ... at start + k / rate of monotonic time.

    Until ``stop`` is set or ``total`` samples are done (None: unbounded); a late
    sample is yielded at once (no catching up by skipping).
    """
    start = time.monotonic()
    k = 0
    while not stop.is_set() and (total is None or k < total):
        delay = start + k / rate - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        yield k
        k += 1


def build_source(scenario: Scenario, rate: float, *, seed: int, input_csv: str = "",
                 earthquake: bool = False, prefetch: float = 10.0,
                 log: Callable[[str], None] | None = None) -> SampleSource:
    """
    The samples of a live run: a replayed ``simulate``-format CSV, or the scenario's.

    A replayed file's time step must be 1 / rate.  ``earthquake`` starts the ground
    motion active (the scenario must have one); ``prefetch`` is in simulated seconds.
    Raises :class:`SourceError` naming the parameter.
    """
    if input_csv:
        try:
            t, u = read_input_csv(input_csv)
        except RecordError as exc:
            raise SourceError(f"parameter input_csv: {exc}") from None
        dt = (t[-1] - t[0]) / (len(t) - 1)
        if abs(dt * rate - 1.0) > 1e-6:
            raise SourceError(f"parameter input_csv: time step {dt:.9g} s does not match "
                              f"rate = {rate} Hz (step {1 / rate:.9g} s)")
        return SampleSource(rate, replay=u)
    excitation = Excitation(scenario, np.random.default_rng(seed),
                            earthquake_active=earthquake)
    if earthquake and not excitation.has_ground_motion:
        raise SourceError("earthquake = true but the configuration has no ground motion")
    return SampleSource(rate, excitation, prefetch=prefetch, log=log)
