"""TickLogger: the same /rosout records as rclpy's logger, the caller named, throttled per site."""
import sys

import pytest
from rcl_interfaces.msg import Log
from rclpy.logging import LoggingSeverity
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from predictive_ik.ros.tick_log import TickLogger
from ros_harness import RosEnv

pytestmark = pytest.mark.dds

TIMEOUT = 10.0      # [s] bound of a wait (never reached by a passing test)
ROSOUT_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _log_lines(log, n):
    """Call the logger n times from one line, throttled; return that line's number."""
    line = sys._getframe().f_lineno + 2
    for k in range(n):
        log.warn(lambda k=k: f'warn {k}', throttle=60.0)
    return line


def test_records_reach_rosout_with_caller_and_throttle():
    with RosEnv() as env:
        node = env.node('tick_log_node')
        log = TickLogger(node.get_logger())
        probe = env.probe()
        records = probe.listen('/rosout', Log, qos=ROSOUT_QOS)
        assert env.spin_until(lambda: node.count_subscribers('/rosout') > 0, TIMEOUT)
        assert log.info('info line')
        assert log.error(lambda: 'error line')
        line = _log_lines(log, 3)              # throttled: only 'warn 0' goes out
        assert log.warn('not throttled')
        mine = lambda: [r for r in records if r.name == log.name]  # noqa: E731
        assert env.spin_until(lambda: len(mine()) >= 4, TIMEOUT)
        env.spin_for(0.2)
        got = mine()
        assert [r.msg for r in got] == ['info line', 'error line', 'warn 0', 'not throttled']
        assert [r.level for r in got] == [Log.INFO, Log.ERROR, Log.WARN, Log.WARN]
        assert got[0].function == 'test_records_reach_rosout_with_caller_and_throttle'
        assert got[0].file.endswith('test_ros_tick_log.py')
        assert got[2].function == '_log_lines' and got[2].line == line


def test_below_the_level_is_not_emitted():
    with RosEnv() as env:
        node = env.node('tick_log_quiet')
        log = TickLogger(node.get_logger())
        assert log.log(log.logger.get_effective_level(), 'at the level')
        assert log.log(LoggingSeverity.DEBUG, lambda: 'debug') is False   # INFO by default
