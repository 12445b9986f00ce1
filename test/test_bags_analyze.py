"""analyze on a synthetic bag with a known TCP offset, and a record -> replay -> analyze trip.

The synthetic run (5 ms ticks): an approach segment (sigma 0 -> 0.1 s), then X1 at
T_tot = 0.5 s with s = 0.8, then a hold. The measured q reaches (static IK) the path point
x(sigma) moved radially by e(sigma) = E0 sin^2(pi sigma / T_tot), so the distance of the
measured TCP to the circle is e exactly. Three commands exceed qd_max of joint 1 and two
measured states exceed qd_max of joint 3.
"""
import json

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from predictive_ik.bags import BagWriter, make_qos
from predictive_ik.bags.analyze import analyze_bag, format_table, main, TOPICS
from predictive_ik.config import load_config
from predictive_ik.paths import path_x1, Trajectory
from predictive_ik.paths.paper import X1_CENTER
from predictive_ik.robot import default_kinematics
from predictive_ik.robot.static_ik import static_ik

DT_NS = 5_000_000          # tick of the synthetic streams [ns]
CMD_LAG_NS = 2_500_000     # a command arrives this long after the state it follows [ns]
T0_NS = 10_000_000_000     # bag time of the first message [ns]
T_TOT = 0.5                # [s]
S = 0.8                    # scaling during the motion [-]
E0 = 3e-3                  # largest radial TCP offset [m]
APPROACH_TICKS, HOLD_TICKS = 20, 20
CMD_BAD = (40, 41, 42)     # main-segment ticks whose command violates qd_max[0]
JS_BAD = (60, 61)          # main-segment ticks whose measured qd violates qd_max[2]


def _types():
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import PoseStamped
    from std_msgs.msg import Float64
    return DiagnosticArray, DiagnosticStatus, KeyValue, PoseStamped, Float64


@pytest.fixture(scope='module')
def synthetic():
    """(ticks, q, e, elbow_z, main mask) of the synthetic run (module doc)."""
    cfg = load_config()
    kin = default_kinematics(cfg)
    path = path_x1()
    traj = Trajectory(path, T_TOT)
    n_main = int(np.ceil(T_TOT / (S * DT_NS * 1e-9)))
    sig_app = np.arange(1, APPROACH_TICKS + 1) * 0.1 / APPROACH_TICKS
    sig_main = np.minimum(np.arange(1, n_main + 1) * S * DT_NS * 1e-9, T_TOT)
    sigma = np.concatenate([sig_app, sig_main, np.full(HOLD_TICKS, T_TOT)])
    main_mask = np.zeros(sigma.size, dtype=bool)
    main_mask[APPROACH_TICKS:APPROACH_TICKS + n_main] = True
    x_sigma = np.where(main_mask | (np.arange(sigma.size) >= APPROACH_TICKS), sigma, 0.0)
    X = traj.x(x_sigma)
    e = np.where(main_mask, E0 * np.sin(np.pi * x_sigma / T_TOT) ** 2, 0.0)
    radial = X - np.asarray(X1_CENTER)
    radial[:, 0] = 0.0                       # X1 lies in the plane x = 0.35 m
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    targets = X + e[:, None] * radial
    q, qk = np.zeros((sigma.size, kin.n)), None
    for k, x in enumerate(targets):
        qk = static_ik(kin, cfg.robot, x, q_seed=qk)
        q[k] = qk
    tcp = np.array([kin.tcp(qk) for qk in q])
    elbow_z = np.array([kin.elbow(qk)[2] for qk in q])
    return dict(cfg=cfg, path=path, traj=traj, sigma=sigma, q=q, e=e, tcp=tcp,
                elbow_z=elbow_z, main=main_mask, n_main=n_main)


def write_bag(bag_path, syn, prefix='/syn', with_path=True):
    """Write the synthetic run as a bag (topics ``prefix`` + the suffixes of analyze.TOPICS)."""
    from predictive_ik.ros.conversions import arrays_to_joint_state, arrays_to_trajectory_point
    from predictive_ik.ros.send_path import path_message, sample_path
    DiagnosticArray, DiagnosticStatus, KeyValue, PoseStamped, Float64 = _types()
    cfg = syn['cfg']
    names, n = list(cfg.robot.joints), cfg.robot.n
    top = {k: prefix + v for k, v in TOPICS.items()}
    types = {'joint_states': 'sensor_msgs/msg/JointState',
             'command': 'trajectory_msgs/msg/JointTrajectoryPoint',
             'scaling': 'std_msgs/msg/Float64', 'tcp_pose': 'geometry_msgs/msg/PoseStamped',
             'status': 'diagnostic_msgs/msg/DiagnosticArray', 'path': 'nav_msgs/msg/Path'}
    base = syn['main'].argmax()
    with BagWriter(bag_path) as bag:
        for key, msgtype in types.items():
            if key != 'path' or with_path:
                bag.add_topic(top[key], msgtype, qos=[make_qos(transient_local=key == 'path')])
        if with_path:
            msg = path_message(sample_path(syn['path'], T_TOT), stamp_ns=T0_NS)
            bag.write(top['path'], T0_NS, serialize_message(msg))
        for k, sig in enumerate(syn['sigma']):
            t = T0_NS + (k + 1) * DT_NS
            qd = np.zeros(n)
            if syn['main'][k] and k - base in JS_BAD:
                qd[2] = 1.5 * cfg.robot.qd_max[2]
            bag.write(top['joint_states'], t, serialize_message(
                arrays_to_joint_state(names, syn['q'][k], qd, np.zeros(n), stamp_ns=t)))
            if k % 2 == 0:
                pose = PoseStamped()
                pose.header.stamp.sec, pose.header.stamp.nanosec = divmod(t, 1_000_000_000)
                pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (
                    float(v) for v in syn['tcp'][k])
                pose.pose.orientation.w = 1.0
                bag.write(top['tcp_pose'], t, serialize_message(pose))
            cmd_qd = np.zeros(n)
            if syn['main'][k] and k - base in CMD_BAD:
                cmd_qd[0] = 2.0 * cfg.robot.qd_max[0]
            s = S if k >= APPROACH_TICKS else 1.0
            bag.write(top['command'], t + CMD_LAG_NS, serialize_message(
                arrays_to_trajectory_point(syn['q'][k], cmd_qd, np.zeros(n), float(sig))))
            bag.write(top['scaling'], t + CMD_LAG_NS, serialize_message(Float64(data=s)))
            if k % 10 == 5:
                state = ('approach' if k < APPROACH_TICKS else
                         'tracking' if syn['main'][k] else 'done')
                st = DiagnosticStatus(name='predictive_ik', message=state, values=[
                    KeyValue(key='state', value=state), KeyValue(key='t_tot', value=str(T_TOT)),
                    KeyValue(key='solve_time_mean', value='0.0004'),
                    KeyValue(key='solve_time_max', value='0.0009'),
                    KeyValue(key='deadline_misses', value=str(k // 50))])
                bag.write(top['status'], t + CMD_LAG_NS + 1,
                          serialize_message(DiagnosticArray(status=[st])))
    return top


def _expected(syn):
    """Return e, elbow z and sigma of the state ticks of the motion.

    The motion: sigma of the paired command < T_tot; state k is paired with command k - 1,
    which arrived before it.
    """
    main = np.flatnonzero(syn['main'])
    ks = main[1:]                                    # state k: command k - 1 is the latest
    paired_sigma = syn['sigma'][ks - 1]
    ks = ks[paired_sigma < T_TOT]
    return syn['e'][ks], syn['elbow_z'][ks], ks


def test_synthetic_bag_known_offset(tmp_path, synthetic):
    bag = tmp_path / 'bag'
    write_bag(bag, synthetic)
    result = analyze_bag(bag)
    m = result.metrics
    e, ez, ks = _expected(synthetic)
    assert m['path_source'].startswith('/syn/predictive_ik/path')
    assert m['t_tot'] == pytest.approx(T_TOT, abs=1e-9)
    assert m['e_max_paper'] == pytest.approx(e.max(), abs=1e-7)
    assert m['e_max_paper'] == pytest.approx(E0, rel=1e-3)
    assert m['e_mean_paper'] == pytest.approx(e.mean(), abs=1e-7)
    assert m['e_max'] >= m['e_max_paper']            # the whole segment holds the motion
    assert m['s_mean'] == pytest.approx(S, abs=1e-12)
    assert m['z_elb_mean'] == pytest.approx(ez.mean(), abs=1e-9)
    assert m['motion_ticks'] == ks.size
    # sim TCP pose every other tick: the same offsets
    assert m['e_max_tcp_pose'] == pytest.approx(E0, rel=1e-2)
    assert m['e_max_tcp_pose'] <= m['e_max'] + 1e-9
    assert m['limit_violations'] == len(CMD_BAD)          # reference qd over the bound
    assert m['command_limit_violations'] == len(CMD_BAD)
    assert m['qd_meas_violations'] == len(JS_BAD)
    assert m['q_meas_violations'] == 0
    assert m['completed'] is True
    assert m['segments'] == 2
    # header stamps: from the first state after the path's first command to the last state
    # of the motion
    assert m['duration'] == pytest.approx((ks.size - 1) * DT_NS * 1e-9, abs=1e-9)
    assert m['recorder_lag_max'] == 0.0
    assert m['t_solve_max'] == pytest.approx(0.0009)
    assert m['deadline_misses'] >= 1
    table = format_table(m)
    assert 'e_max' in table and f'{m["e_max"]:.4g}' in table


def test_path_argument_overrides_and_cli(tmp_path, synthetic, capsys):
    bag = tmp_path / 'bag'
    write_bag(bag, synthetic, with_path=False)
    with pytest.raises(Exception, match='no /predictive_ik/path'):
        analyze_bag(bag)
    out = tmp_path / 'out'
    assert main([str(bag), '--out', str(out), '--path', 'X1', '--t-tot', str(T_TOT)]) == 0
    m = json.loads((out / 'metrics.json').read_text())
    e, _, _ = _expected(synthetic)
    assert m['e_max'] == pytest.approx(e.max(), abs=1e-9)   # exact circle: rounding only
    assert m['path_source'] == '--path X1'
    for name in ('path.png', 'joints.png', 'scaling.png'):
        assert (out / name).stat().st_size > 1000
    assert 'e_max' in capsys.readouterr().out
    assert main([str(tmp_path / 'missing')]) == 2


@pytest.mark.dds
def test_record_replay_analyze_round_trip(tmp_path, synthetic):
    """Replaying the synthetic bag into the recorder gives a bag with the same metrics."""
    from predictive_ik.ros.record_node import RecordNode
    from predictive_ik.ros.replay_node import ReplayNode
    from ros_harness import RosEnv

    with RosEnv() as env:
        original = tmp_path / 'original'
        top = write_bag(original, synthetic, prefix=env.namespace)
        replay = env.add(ReplayNode(original, rate=1.0, autostart=False, context=env.context,
                                    namespace=env.namespace))
        rec = env.add(RecordNode(tmp_path / 'recorded', topics=list(top.values()),
                                 context=env.context, namespace=env.namespace))
        assert env.spin_until(lambda: len(rec.recorded_topics) == len(top) and all(
            p.get_subscription_count() >= 1 for p in replay.publishers_by_topic.values()), 10.0)
        replay.start()
        assert env.spin_until(lambda: replay.done and all(
            rec.bag.count(t) == n for t, n in _counts(original).items()), 10.0)
    a = analyze_bag(original).metrics
    b = analyze_bag(tmp_path / 'recorded').metrics
    print('original:', json.dumps({k: a[k] for k in ('e_max', 'e_mean', 's_mean', 'z_elb_mean',
                                                     'limit_violations', 'duration')}))
    print('recorded:', json.dumps({k: b[k] for k in ('e_max', 'e_mean', 's_mean', 'z_elb_mean',
                                                     'limit_violations', 'duration')}))
    for key in ('e_max', 'e_max_tcp_pose', 't_tot', 's_mean'):
        assert b[key] == pytest.approx(a[key], abs=1e-9), key
    # receive times change by the replay jitter: a sample may move across the window edges
    for key in ('e_mean', 'z_elb_mean', 'e_mean_tcp_pose'):
        assert b[key] == pytest.approx(a[key], rel=2e-2), key
    assert b['duration'] == pytest.approx(a['duration'], abs=3 * DT_NS * 1e-9)
    assert b['recorder_lag_p50'] > 0.0      # receive times of the recorder, stamps kept
    for key in ('limit_violations', 'command_limit_violations', 'qd_meas_violations',
                'q_meas_violations', 'completed', 'segments', 'joint_states', 'commands'):
        assert b[key] == a[key], key


def _counts(bag):
    from predictive_ik.bags import bag_topics
    return {t: info.count for t, info in bag_topics(bag).items()}
