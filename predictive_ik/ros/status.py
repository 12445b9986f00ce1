"""The IK node's 10 Hz status (diagnostic_msgs/DiagnosticArray), built in stages.

A status costs more than a tick can spare at once, so it is made in :data:`STAGES` pieces of
0.1-0.3 ms, each run by a tick that has time left: 1 task errors (two TCP evaluations),
2 values and their strings (into the message built once), 3 publish, 4 garbage collection.
"""
import time
from typing import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

#: Stages of a status message [-].
STAGES = 4
#: A tick runs a stage only when it has used less than this share of T [-].
BUDGET = 0.6
#: A stage waits at most this many ticks for a tick with time to spare [-].
MAX_WAIT = 10


def level(values: dict, T: float) -> bytes:
    """Return the level: ERROR after a guard trip, WARN on a stale state or a slow tick."""
    if int(values['guard_trips']):
        return DiagnosticStatus.ERROR
    if values['joint_states_stale'] or values['solve_time_max'] > T:
        return DiagnosticStatus.WARN
    return DiagnosticStatus.OK


class StagedStatus:
    """One DiagnosticStatus named ``name``, made by :meth:`work` in stages.

    Args:
        name, hardware_id: of the DiagnosticStatus.
        errors: () -> (task error, measured task error) [m] (stage 1).
        values: (errors) -> dict of the entries (stage 2).
        level: (values) -> DiagnosticStatus level byte (stage 2).
        publish: (msg) -> None (stage 3).
        collect: () -> None, garbage collection (stage 4).
        stamp: () -> builtin_interfaces/Time of the message.
    """

    def __init__(self, name: str, hardware_id: str, errors: Callable, values: Callable,
                 level: Callable, publish: Callable, collect: Callable, stamp: Callable):
        """Build the message once."""
        self._errors, self._values, self._level = errors, values, level
        self._publish, self._collect, self._stamp = publish, collect, stamp
        self.msg = DiagnosticArray(status=[DiagnosticStatus(name=name, hardware_id=hardware_id)])
        self._kvs = []
        self.stage = 0              # next piece of the pending status (0: none)
        self.wait = 0               # ticks the pending stage has waited
        self.count = 0              # statuses published
        self._err = None

    def request(self) -> None:
        """Start a status (the 10 Hz timer); a pending one is not restarted."""
        if self.stage == 0:
            self.stage = 1

    def tick(self, t_start: float, T: float) -> None:
        """Run stages in the time the tick that started at ``t_start`` [s] has left."""
        if not self.stage:
            return
        stage = self.stage
        # a stage deferred for MAX_WAIT ticks runs anyway (slow ticks all along)
        self.work(t_start + BUDGET * T if self.wait < MAX_WAIT else float('inf'))
        self.wait = self.wait + 1 if self.stage == stage else 0

    def work(self, budget_end: float) -> None:
        """Run stages while ``perf_counter() < budget_end`` [s]."""
        while self.stage and time.perf_counter() < budget_end:
            stage = self.stage
            if stage == 1:
                self._err = self._errors()
            elif stage == 2:
                self._fill(self._values(self._err))
            elif stage == 3:
                self.msg.header.stamp = self._stamp()
                self._publish(self.msg)
                self.count += 1
            elif stage == 4:
                self._collect()
            self.stage = stage + 1 if stage < STAGES else 0

    def _fill(self, values: dict) -> None:
        st = self.msg.status[0]
        st.level = self._level(values)
        st.message = str(values['state'])
        if len(self._kvs) != len(values):        # first status: the KeyValues, built once
            self._kvs[:] = [KeyValue(key=k) for k in values]
            st.values = self._kvs
        for kv, v in zip(self._kvs, values.values()):
            kv.value = str(v)
