"""The IK node's timing figures as named structures (no ROS): a status window and counters."""
from dataclasses import dataclass


@dataclass
class StatusWindow:
    """Tick timing over one status period [s]; reset after each status message."""

    ticks: int = 0
    step_sum: float = 0.0        #: whole tick (step + publication) [s]
    step_max: float = 0.0
    period_sum: float = 0.0      #: tick-to-tick interval [s]
    period_max: float = 0.0
    ik_sum: float = 0.0          #: the IK step alone (PredictiveIK.step) [s]
    ik_max: float = 0.0

    def add_period(self, period: float) -> None:
        """Account one tick-to-tick interval [s]."""
        self.period_sum += period
        if period > self.period_max:
            self.period_max = period

    def add_tick(self, step: float, ik: float) -> None:
        """Account one tick: its whole duration and the IK step's [s]."""
        self.ticks += 1
        self.step_sum += step
        if step > self.step_max:
            self.step_max = step
        self.ik_sum += ik
        if ik > self.ik_max:
            self.ik_max = ik

    def reset(self) -> None:
        """Start a new window."""
        self.ticks = 0
        self.step_sum = self.step_max = self.period_sum = self.period_max = 0.0
        self.ik_sum = self.ik_max = 0.0

    def means(self) -> dict:
        """Mean and max of the window: solve_time_*, ik_step_time_*, tick_period_* [s]."""
        k = self.ticks
        return {
            'solve_time_mean': self.step_sum / k if k else 0.0, 'solve_time_max': self.step_max,
            'ik_step_time_mean': self.ik_sum / k if k else 0.0, 'ik_step_time_max': self.ik_max,
            'tick_period_mean': self.period_sum / k if k else 0.0,
            'tick_period_max': self.period_max,
        }


@dataclass
class TickCounters:
    """Counts since the node started [-] (and the slowest tick [s])."""

    ticks: int = 0
    commands_published: int = 0
    deadline_misses: int = 0     #: late or slow ticks
    late_periods: int = 0        #: interval > LATE_PERIOD_FACTOR T
    slow_steps: int = 0          #: tick work > T
    guard_trips: int = 0         #: commands replaced by the final limit guard
    step_time_max: float = 0.0   #: slowest tick of the run [s]

    def add_tick(self, late: bool, step: float, T: float) -> None:
        """Account one tick: ``late`` period, ``step`` duration [s] against the period T [s]."""
        slow = step > T
        self.ticks += 1
        self.slow_steps += slow
        self.deadline_misses += late or slow
        if step > self.step_time_max:
            self.step_time_max = step

    def values(self) -> dict:
        """Return the counters as status entries."""
        return {'solve_time_max_total': self.step_time_max, 'ticks': self.ticks,
                'deadline_misses': self.deadline_misses, 'late_periods': self.late_periods,
                'slow_steps': self.slow_steps, 'guard_trips': self.guard_trips}
