"""Tick trace: a preallocated ring of what the 1 ms loop and the other callbacks did, for debug.

Each record is one row of int64: ``(kind, start, duration, flags, extra)`` with ``start`` the
monotonic clock (``time.perf_counter_ns``) [ns] and ``duration`` [ns]. ``kind`` is one of
:data:`KINDS` (the tick, the other callbacks, the path worker's jobs); ``flags`` are the
:data:`FLAG_NAMES` bits of a tick (what it did besides the step); ``extra`` is the tick's period
[ns] for a tick, else 0. Writing a row is a few item stores into the preallocated array (no
allocation); the ring keeps the last ``size`` rows. :meth:`TickTrace.save` writes them to a
``.npz`` file (``rows`` and the names), read back by :func:`load_trace`.
"""
import time

import numpy as np

#: Record kinds (column 0).
TICK, STATUS, STATE, PATH, SERVICE, PARAMETERS, WORKER, GC = range(8)
KINDS = ('tick', 'status', 'state', 'path', 'service', 'parameters', 'worker', 'gc')
#: Tick flags (column 3): bits set by the tick's parts.
F_POLL, F_ADOPT, F_CONFIG, F_EVENT, F_WORKER_BUSY, F_NO_STATE = (1 << i for i in range(6))
FLAG_NAMES = ('poll', 'adopt', 'config', 'event', 'worker_busy', 'no_state')
#: Columns of a row.
COLUMNS = ('kind', 'start_ns', 'duration_ns', 'flags', 'extra')


class TickTrace:
    """Ring buffer of ``size`` rows (see the module docstring); ``size = 0``: disabled."""

    def __init__(self, size: int):
        """Preallocate ``size`` rows of :data:`COLUMNS` (int64)."""
        self.size = int(size)
        self.rows = np.zeros((max(self.size, 1), len(COLUMNS)), dtype=np.int64)
        self.count = 0

    def add(self, kind: int, start_ns: int, duration_ns: int, flags: int = 0,
            extra: int = 0) -> None:
        """Store one row (overwrites the oldest once the ring is full)."""
        if self.size:
            row = self.rows[self.count % self.size]
            row[0], row[1], row[2], row[3], row[4] = kind, start_ns, duration_ns, flags, extra
            self.count += 1

    def span(self, kind: int, start_ns: int) -> None:
        """Store a row of ``kind`` from ``start_ns`` to now."""
        if self.size:
            self.add(kind, start_ns, time.perf_counter_ns() - start_ns)

    def ordered(self) -> np.ndarray:
        """Return the stored rows, oldest first."""
        n = min(self.count, self.size)
        if n < self.size:
            return self.rows[:n].copy()
        k = self.count % self.size
        return np.concatenate([self.rows[k:], self.rows[:k]])

    def save(self, path: str) -> None:
        """Write the rows (oldest first) and the names to ``path`` (.npz)."""
        np.savez(path, rows=self.ordered(), kinds=np.array(KINDS),
                 flags=np.array(FLAG_NAMES), columns=np.array(COLUMNS))


def load_trace(path: str) -> np.ndarray:
    """Return the rows of a trace file written by :meth:`TickTrace.save`."""
    with np.load(path) as data:
        return data['rows']
