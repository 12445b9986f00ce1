"""Process tuning of the 1 kHz node: garbage collector off the 1 ms path, GIL switch interval.

The collector is frozen and disabled while the node runs; the node collects young
generations in its status work (all of them every ``GC_FULL_EVERY`` statuses). The thread
switch interval is shortened so that a worker thread gives the GIL back to the 1 ms loop
quickly. :meth:`ProcessTuning.restore` puts both back.
"""
import gc
import sys

#: Python thread switch interval while the node runs [s] (default 5 ms).
SWITCH_INTERVAL = 2e-4
#: Full garbage collection every this many status periods (young generations every period).
GC_FULL_EVERY = 100


class ProcessTuning:
    """Applied on construction; ``restore()`` undoes it (idempotent)."""

    def __init__(self, disable_gc: bool = True, switch_interval: float = SWITCH_INTERVAL):
        """Set the switch interval [s] and, with ``disable_gc``, freeze and disable the GC."""
        self._switch = sys.getswitchinterval()
        sys.setswitchinterval(switch_interval)
        self.gc_disabled = False
        self._gc_was_enabled = gc.isenabled()
        if disable_gc:
            gc.collect()
            gc.freeze()
            gc.disable()
            self.gc_disabled = True
        self._collections = 0

    def collect(self) -> None:
        """One collection step of the status work (when the GC is disabled)."""
        if self.gc_disabled:
            self._collections += 1
            gc.collect(0 if self._collections % GC_FULL_EVERY else 2)

    def restore(self) -> None:
        """Unfreeze and re-enable the GC, restore the switch interval."""
        if self.gc_disabled:
            self.gc_disabled = False
            gc.unfreeze()
            if self._gc_was_enabled:
                gc.enable()
        if self._switch is not None:
            sys.setswitchinterval(self._switch)
            self._switch = None
