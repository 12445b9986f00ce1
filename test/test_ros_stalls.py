"""Short stalls do not cost the path; sustained drift still stops it (ik_node in process).

The plant is the ideal echo that continues a missed command at its velocity (as sim_node
does). A stall of the joint states pauses its publications for 30 ms; a stall of the commands
blocks the whole executor for 30 ms (the IK node, the plant and the probe stop together, as
when the machine does not run the process).
"""
import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import pytest

from conftest import assert_commands_safe, EchoPlant, HOME_TCP, ik_node, KIN, path_msg, \
    path_publisher, status_dict
from ros_harness import RosEnv

pytestmark = pytest.mark.dds

TIMEOUT = 30.0          # [s] bound of a wait
STALL = 0.03            # [s]
#: The joint-state pause: 30 ms left the IK node only 10 ms past state_timeout (20 ms) to see
#: the gap; 45 ms is still well inside state_brake_timeout (0.1 s).
STATE_STALL = 0.045     # [s]


def _line(length=0.15):
    end = HOME_TCP + [0.0, length, 0.0]
    return HOME_TCP + np.linspace(0.0, 1.0, 30)[:, None] * (end - HOME_TCP), end


def _status_after(env, status, predicate):
    n = len(status)
    assert env.spin_until(lambda: len(status) > n and predicate(status_dict(status[-1])),
                          TIMEOUT)
    return status_dict(status[-1])


def _tracking(env, t_tot):
    """Start an IK node, send the line at t_tot and wait until it tracks past sigma 0.3 s.

    Returns (ik node, status messages, end point of the line).
    """
    ik = ik_node(env)
    status = env.probe().listen('predictive_ik/status', DiagnosticArray)
    pub = path_publisher(env)
    assert env.spin_until(lambda: ik.have_state and ik.ticks > 20, TIMEOUT)
    pts, end = _line()
    pub.publish(path_msg(pts, t_tot))
    assert env.spin_until(lambda: ik.state == 'tracking' and ik.ctl.cmd.sigma > 0.3,
                          TIMEOUT)
    return ik, status, end


@pytest.mark.parametrize('what', ['joint_states', 'commands'])
def test_a_30_ms_stall_while_tracking_does_not_cost_the_path(what):
    with RosEnv() as env:
        plant = env.add(EchoPlant(env.context, env.namespace, continuing=True))
        ik, status, end = _tracking(env, 1.0)
        f = ik.follower
        gaps0, ticks0 = f.state_gaps, f.tick_gaps
        staller = env.node('staller')
        timers = []

        def stall():
            timers[0].cancel()
            if what == 'commands':
                time.sleep(STALL)           # nothing in this process runs meanwhile
            else:
                plant.paused = False

        if what == 'joint_states':
            plant.paused = True
        timers.append(staller.create_timer(STATE_STALL if what == 'joint_states' else 0.001,
                                           stall))
        assert env.spin_until(lambda: ik.state == 'done', TIMEOUT), list(ik.events)
        st = _status_after(env, status, lambda s: s['state'] == 'done')
        states = [e for e in ik.events if e.startswith('state ')]
        assert not any(e.startswith('state stopping') for e in states), states
        assert int(st['state_stops']) == 0 and int(st['drift_stops']) == 0, st
        if what == 'joint_states':
            # counted as a state gap; on a loaded machine the IK node's own ticks may be late
            # through the same window, and the state age that its late ticks explain is not
            # the states' fault: then it is counted as a tick gap
            assert f.state_gaps > gaps0 or f.tick_gaps > ticks0, st
            assert int(st['state_gaps']) + int(st['tick_gaps']) >= 1, st
        else:
            assert f.tick_gaps > ticks0 and int(st['tick_gaps']) >= 1, st
        assert np.linalg.norm(KIN.tcp(ik.ctl.z[:, 0]) - end) < 1e-3
        assert_commands_safe(plant.commands)
        print(f'{what} stall: {st["state_gaps"]} state gaps, {st["tick_gaps"]} tick gaps, '
              f'{st["drift_excess"]} drift excesses')


def test_sustained_drift_stops_safely():
    with RosEnv() as env:
        plant = env.add(EchoPlant(env.context, env.namespace))
        ik, status, _ = _tracking(env, 1.5)
        plant.offset[4] = 0.1               # iiwa_3 measured 0.1 rad off, and stays so
        assert env.spin_until(lambda: ik.state == 'stopping', TIMEOUT), list(ik.events)
        assert ik.stop_records[-1]['reason'] == 'drift'
        assert ik.last_rejected[0] == 'JointState.position[iiwa_3]'
        assert env.spin_until(lambda: ik.state == 'idle', TIMEOUT)
        st = _status_after(env, status, lambda s: s['state'] == 'idle')
        assert int(st['drift_stops']) == 1, st      # (its first 0.2 s counted as an excess)
        env.spin_for(0.2)
        assert ik.state == 'idle' and ik.follower.resume_pending is None   # the path dropped
        assert_commands_safe(plant.commands)
