"""Metrics of Tables I-III on synthetic logs with known answers; table layout."""
import numpy as np
import pytest

from predictive_ik.errors import InputError
from predictive_ik.evaluation.metrics import (acceleration_jumps, chatter_metrics,
                                              compute_metrics, LIMIT_TOL, limit_violation_ticks,
                                              METRIC_KEYS, motion_window,
                                              reference_torque, rest_tick, REST_VELOCITY,
                                              swing_count, SWING_FRACTION, SWING_WINDOW,
                                              torque_metrics)
from predictive_ik.evaluation.paper import paper_table1, paper_table2, paper_table3
from predictive_ik.evaluation.tables import (aggregate, cell, paper_comparison, table1, table2,
                                             tables_markdown, whole_run_table)
from predictive_ik.paths import path_x1, path_x2

N = 9
T = 1e-3
LOWER = -np.array([[3.0] * N, [1.5] * N, [12.0] * N])
UPPER = -LOWER


def _log(k: int, t_tot: float, tcp: np.ndarray, s=None, elbow=None, solve=None) -> dict:
    """Make a log of k ticks whose nominal time passes T_tot at k / 2."""
    sigma = np.linspace(0.0, 2.0 * t_tot, k, endpoint=False) + t_tot / k
    return {'t': T * np.arange(1, k + 1), 'q': np.zeros((k, N)), 'qd': np.zeros((k, N)),
            'qdd': np.zeros((k, N)), 'sigma': sigma,
            's': np.ones(k) if s is None else s, 'tcp': tcp,
            'elbow_z': np.full(k, 1.5) if elbow is None else elbow,
            'solve_time': np.full(k, 2e-4) if solve is None else solve}


def _circle_offset(path, k: int, offset: float) -> np.ndarray:
    """TCP points offset radially outwards by ``offset`` [m] from the circle path."""
    ells = np.linspace(0.0, path.length, k)
    p = path.points(ells)
    radial = (p - path.center) / path.radius
    return p + offset * radial


def test_circle_offset_gives_exact_error():
    path = path_x1()
    k = 1000
    log = _log(k, 2.0, _circle_offset(path, k, 1e-3))
    m = compute_metrics(log, path, 2.0, LOWER, UPPER, T)
    assert m['e_max'] == pytest.approx(1e-3, abs=1e-9)
    assert m['e_mean'] == pytest.approx(1e-3, abs=1e-9)
    assert set(METRIC_KEYS) <= set(m)
    assert m['limit_violations'] == 0 and m['deadline_misses'] == 0


def test_sine_offset_along_its_normal_plane():
    """X2 (generic distance): points pushed out of the plane y = 0.1 by 1 mm."""
    path = path_x2()
    k = 400
    tcp = path.points(np.linspace(0.0, path.length, k)) + np.array([0.0, 1e-3, 0.0])
    m = compute_metrics(_log(k, 1.6, tcp), path, 1.6, LOWER, UPPER, T)
    assert m['e_max'] == pytest.approx(1e-3, abs=1e-9)
    assert m['e_mean'] == pytest.approx(1e-3, abs=1e-9)


def test_motion_window_uses_sigma_below_t_tot():
    """s_mean, z_elb_mean, e_*_paper over sigma < T_tot only; e_max, e_mean over the whole run."""
    path = path_x1()
    k = 1000
    t_tot = 2.0
    log = _log(k, t_tot, _circle_offset(path, k, 1e-3))
    win = motion_window(log['sigma'], t_tot)
    assert win.sum() == 500 and win[:500].all() and not win[500:].any()
    log['s'] = np.where(win, 0.4, 1.0)
    log['elbow_z'] = np.where(win, 1.6, 0.0)
    log['tcp'][~win] += 0.5 * (log['tcp'][~win] - path.center)   # 0.125 m off, outside
    m = compute_metrics(log, path, t_tot, LOWER, UPPER, T)
    assert m['s_mean'] == pytest.approx(0.4, abs=1e-12)
    assert m['z_elb_mean'] == pytest.approx(1.6, abs=1e-12)
    assert m['e_max_paper'] == pytest.approx(1e-3, abs=1e-9)
    assert m['e_mean_paper'] == pytest.approx(1e-3, abs=1e-9)
    # after sigma passed T_tot the TCP is 1.5 (R + 1 mm) from the centre: 0.1265 m off
    assert m['e_max'] == pytest.approx(0.5 * 0.251 + 1e-3, abs=1e-9)
    assert m['e_mean'] == pytest.approx(0.5 * (1e-3 + 0.5 * 0.251 + 1e-3), abs=1e-9)
    assert m['duration'] == pytest.approx(0.5)
    assert m['completed'] is True
    # qd = 0 throughout: at rest on the first tick with sigma >= T_tot (k = 500, t = 0.501 s)
    assert m['finished'] is True and m['t_finish'] == pytest.approx(0.501)
    # an unfinished run: the whole log is the motion
    log['sigma'] = log['sigma'] * 0.25
    m = compute_metrics(log, path, t_tot, LOWER, UPPER, T)
    assert m['completed'] is False and m['duration'] == pytest.approx(1.0)
    assert m['s_mean'] == pytest.approx(0.7, abs=1e-12)
    assert m['finished'] is False and m['t_finish'] is None


def test_rest_is_the_first_still_tick_after_t_tot():
    k, t_tot = 1000, 2.0
    log = _log(k, t_tot, _circle_offset(path_x1(), k, 0.0))
    log['qd'][:700, 3] = 0.2                       # still moving until tick 699
    log['qd'][700:800, 5] = 0.5 * REST_VELOCITY    # below the threshold: at rest
    log['qd'][850, 0] = 2.0 * REST_VELOCITY        # a later twitch does not matter
    assert rest_tick(log['sigma'], log['qd'], t_tot) == 700
    log['qd'][:, 8] = -REST_VELOCITY               # |qd| = threshold is not rest
    assert rest_tick(log['sigma'], log['qd'], t_tot) is None
    m = compute_metrics(log, path_x1(), t_tot, LOWER, UPPER, T)
    assert m['finished'] is False and m['completed'] is True


def test_chatter_share_and_jerk_on_known_signals():
    """Period-3 self-motion on one joint: a known share of ticks above 6 rad/s^2 jumps."""
    k = 300
    qdd = np.zeros((k, N))
    qdd[:, 0] = 3.0                                # tick 0: jump 3 from rest, then constant
    qdd[100:160, 4] = np.tile([11.0, -10.0, 0.5], 20)   # jumps 11, 21, 10.5, 10.5, ...
    qdd[160, 4] = 0.5                              # stays: no jump at 160 (0.5 -> 0.5)
    qdd[161:, 4] = 0.0                             # jump 0.5 at 161
    c = chatter_metrics(qdd, LOWER[2], UPPER[2], T)
    # ticks 100..159 all jump by > 6 (11, 21, 10.5, 10.5, ...); none elsewhere
    assert c['chatter_ticks'] == 60
    assert c['chatter'] == pytest.approx(60 / k)
    assert c['qdd_jump_max'] == pytest.approx(21.0)
    da = np.zeros((k, N))
    da[0, 0] = 3.0
    da[100:160, 4] = [11.0] + [-21.0, 10.5, 10.5] * 19 + [-21.0, 10.5]
    da[161, 4] = -0.5
    np.testing.assert_allclose(acceleration_jumps(qdd), da, atol=1e-12)
    assert c['jerk_rms'] == pytest.approx(np.sqrt(np.sum(da ** 2) / (k * N)) / T)
    # the threshold is half of the 12 rad/s^2 bound: 6.0 is not chatter, 6.01 is
    step = np.zeros((4, N))
    step[2:, 1] = 6.0
    assert chatter_metrics(step, LOWER[2], UPPER[2], T)['chatter_ticks'] == 0
    step[2:, 1] = 6.01
    assert chatter_metrics(step, LOWER[2], UPPER[2], T)['chatter_ticks'] == 1
    # per joint: a joint with a 2 rad/s^2 bound chatters above 1 rad/s^2
    lo, hi = LOWER[2].copy(), UPPER[2].copy()
    lo[1], hi[1] = -2.0, 2.0
    step[2:, 1] = 1.5
    assert chatter_metrics(step, lo, hi, T)['chatter_ticks'] == 1


def _swings_brute_force(a: np.ndarray, lo: float, hi: float, window: int) -> int:
    """Count the swings of one joint by their definition, pair of ticks by pair of ticks.

    A swing: ticks k1 < k2 at one bound, no tick of that bound between them, some tick at the
    other bound in between, and k2 - k1 <= window.
    """
    side = np.where(a >= SWING_FRACTION * hi, 1, np.where(a <= SWING_FRACTION * lo, -1, 0))
    count = 0
    for k1 in np.flatnonzero(side):
        same = np.flatnonzero(side[k1 + 1:] == side[k1])
        if not same.size:
            continue
        k2 = k1 + 1 + same[0]
        if np.any(side[k1 + 1:k2] == -side[k1]) and k2 - k1 <= window:
            count += 1
    return count


def test_swings_count_excursions_between_the_bounds():
    """Bound, other bound, back within 50 ms is a swing; a switch held longer is not."""
    k, w = 400, int(round(SWING_WINDOW / T))
    assert w == 50
    qdd = np.zeros((k, N))
    # joint 0: +12 (10-19), -12 (30-39), +12 (50-59): back within 50 - 19 = 31 ticks: 1 swing;
    # then -12 at 150-159: +12 -> -12 -> ... the -12 run at 30-39 had +12 on both sides
    qdd[10:20, 0], qdd[30:40, 0], qdd[50:60, 0], qdd[150:160, 0] = 12.0, -12.0, 12.0, -12.0
    # joint 1: a time-optimal switch, +12 for 100 ticks, then -12 held: no swing
    qdd[0:100, 1], qdd[106:250, 1] = 12.0, -12.0
    # joint 2: a period-8 oscillation between +-10 (above 0.8 of the bound), 10 periods
    qdd[200:280, 2] = np.tile([10.0] * 4 + [-10.0] * 4, 10)
    # joint 3: the same at +-9, below 0.8 of the bound: not at a bound
    qdd[200:280, 3] = np.tile([9.0] * 4 + [-9.0] * 4, 10)
    counts = [swing_count(qdd[:, j:j + 1], LOWER[2, :1], UPPER[2, :1], w) for j in range(N)]
    assert counts[:4] == [1, 0, 18, 0]
    assert swing_count(qdd, LOWER[2], UPPER[2], w) == 19
    # against the definition on random bang-bang signals
    rng = np.random.default_rng(3)
    for _ in range(20):
        a = rng.choice([-12.0, -11.0, 0.0, 11.0, 12.0], size=(300, 1),
                       p=[0.05, 0.05, 0.8, 0.05, 0.05])
        a = np.repeat(a[::3], 3, axis=0)
        assert swing_count(a, LOWER[2, :1], UPPER[2, :1], w) == _swings_brute_force(
            a[:, 0], LOWER[2, 0], UPPER[2, 0], w)
    # in compute_metrics: over the motion, and per second of it
    log = _log(1000, 2.0, _circle_offset(path_x1(), 1000, 0.0))
    log['qd'][:600, 2] = 0.1                         # at rest from tick 600
    log['qdd'][200:280, 2] = qdd[200:280, 2]
    log['qdd'][700:780, 2] = qdd[200:280, 2]         # after rest: not counted
    m = compute_metrics(log, path_x1(), 2.0, LOWER, UPPER, T)
    assert m['swings'] == 18
    assert m['swing_rate'] == pytest.approx(18 / 0.601)


def test_chatter_is_taken_until_rest():
    """Jumps after rest are outside the motion; the share's denominator is the motion."""
    k, t_tot = 1000, 2.0
    log = _log(k, t_tot, _circle_offset(path_x1(), k, 0.0))
    log['qd'][:600, 2] = 0.1                         # at rest from tick 600
    log['qdd'][10:20:2, 2] = 8.0                     # 5 pulses: ticks 10..19 all jump by 8
    log['qdd'][900:910:2, 2] = 8.0                   # after rest: not counted
    m = compute_metrics(log, path_x1(), t_tot, LOWER, UPPER, T)
    assert m['finished'] is True and m['t_finish'] == pytest.approx(0.601)
    assert m['chatter_ticks'] == 10
    assert m['chatter'] == pytest.approx(10 / 601)
    assert m['jerk_rms'] == pytest.approx(np.sqrt(10 * 64.0 / (601 * N)) / T)


def test_solve_time_statistics_and_deadline_misses():
    path = path_x1()
    k = 1000
    solve = np.full(k, 1e-4)
    solve[[10, 20, 30]] = [1.5e-3, 2e-3, 0.99e-3]
    m = compute_metrics(_log(k, 2.0, _circle_offset(path, k, 0.0), solve=solve), path, 2.0,
                        LOWER, UPPER, T)
    assert m['deadline_misses'] == 2
    assert m['t_solve_max'] == pytest.approx(2e-3)
    assert m['t_solve_mean'] == pytest.approx((997 * 1e-4 + 4.49e-3) / k)
    assert 1e-4 <= m['t_solve_p99'] <= 2e-3


def test_limit_violations_counted_per_tick():
    k = 50
    log = {'q': np.zeros((k, N)), 'qd': np.zeros((k, N)), 'qdd': np.zeros((k, N))}
    log['q'][3, 2] = 3.0 + 2 * LIMIT_TOL            # over
    log['q'][4, 2] = 3.0 + 0.5 * LIMIT_TOL          # within the tolerance
    log['qd'][5, 0] = -1.6                          # under
    log['qdd'][5, 8] = 13.0                         # same tick: counted once
    log['qdd'][6, 1] = -12.5
    assert np.flatnonzero(limit_violation_ticks(log, LOWER, UPPER)).tolist() == [3, 5, 6]
    log['q_meas'] = np.zeros((k, N))
    log['q_meas'][7, 0] = -3.1
    log['tau'] = np.zeros((k, N))
    log['tau'][8, 4] = 101.0
    tau_max = np.full(N, 100.0)
    assert np.flatnonzero(limit_violation_ticks(log, LOWER, UPPER, tau_max)).tolist() == \
        [3, 5, 6, 7, 8]


def test_torque_demand_and_saturation_counted_per_tick():
    tau_lim = np.full(N, 100.0)
    tau_ref = np.zeros((20, N))
    tau_ref[2, 0] = 130.0                           # ratio 1.3
    tau_ref[2, 3] = -101.0                          # same tick: counted once
    tau_ref[5, 8] = -100.0                          # at the limit: not over
    tau_ref[9, 1] = 100.5
    tau_ref[11, 2] = 100.0 * (1.0 + 1e-9)           # on its row to the solver's accuracy
    tau_ref[12, 6] = -(100.0 + 2e-6)                # over by more than LIMIT_TOL
    applied = np.clip(tau_ref, -tau_lim, tau_lim)
    m = torque_metrics(tau_ref, tau_lim, applied, tau_lim)
    assert m['torque_demand'] == pytest.approx(1.3)
    assert m['torque_over_ticks'] == 3               # ticks 2, 9, 12
    assert m['torque_saturated_ticks'] == 5          # ticks 2, 5 (at the limit), 9, 11, 12
    ideal = torque_metrics(tau_ref, tau_lim)
    assert ideal['torque_saturated_ticks'] is None and ideal['torque_over_ticks'] == 3
    assert torque_metrics(None, None) == {'torque_demand': None, 'torque_over_ticks': None,
                                          'torque_saturated_ticks': None}
    with pytest.raises(InputError, match='tau_limit'):
        torque_metrics(tau_ref, np.zeros(N))


def test_reference_torque_is_mass_matrix_times_qdd_plus_bias():
    from predictive_ik.robot.kinematics import default_kinematics
    kin = default_kinematics()
    rng = np.random.default_rng(3)
    q, qd, qdd = (rng.uniform(-1.0, 1.0, (4, kin.n)) for _ in range(3))
    tau = reference_torque(kin.inverse_dynamics, q, qd, qdd)
    for k in range(4):               # the move of tick k acts from the state of row k - 1
        j = max(k - 1, 0)
        bias = kin.inverse_dynamics(q[j], qd[j], np.zeros(kin.n))
        brute = kin.mass_matrix(q[j]) @ qdd[k] + bias
        np.testing.assert_allclose(tau[k], brute, rtol=1e-9, atol=1e-9)
    with pytest.raises(InputError, match='shape'):
        reference_torque(kin.inverse_dynamics, q, qd[:2], qdd)


def test_bad_input_is_rejected():
    path = path_x1()
    with pytest.raises(InputError, match='t_tot'):
        compute_metrics(_log(10, 1.0, _circle_offset(path, 10, 0.0)), path, 0.0, LOWER,
                        UPPER, T)


def _record(path, t, method, seed, e_max, plant='ideal', chatter=0.01):
    return {'path': path, 't_tot': t, 'method': method, 'seed': seed, 'plant': plant,
            'e_max': 2 * e_max, 'e_mean': e_max / 5, 'e_max_paper': e_max,
            'e_mean_paper': e_max / 10, 's_mean': 0.5, 'z_elb_mean': 1.6,
            'chatter': chatter, 'chatter_ticks': int(1000 * chatter), 'qdd_jump_max': 7.0,
            'jerk_rms': 300.0, 'finished': seed != 2, 't_finish': 1.2,
            't_solve_mean': 2e-4, 't_solve_p99': 5e-4, 't_solve_max': 1e-3,
            'deadline_misses': 1, 'limit_violations': 0, 'solver_failures': 0,
            'duration': 1.0, 'completed': True, 'ticks': 1000, 'file': 'x.npz'}


def test_paper_values_are_packaged():
    assert paper_table1('X1', 0.5, 'local')['e_max'] == pytest.approx(1.17e-1)
    assert paper_table1('X2', 2.0, 'predictive-p5')['z_elb_mean'] == pytest.approx(1.46)
    assert paper_table1('X1', 3.0, 'local') is None
    assert paper_table2('2d', 'predictive-p3')['s_mean'] == pytest.approx(0.594)
    assert paper_table3('predictive-p5')['t_max'] == pytest.approx(2.3e-3)


def test_aggregate_means_over_seeds_and_table_cells():
    recs = [_record('X1', 2.0, 'local', 1, 1e-2), _record('X1', 2.0, 'local', 2, 3e-2),
            _record('X1', 2.0, 'predictive-p3', 1, 1e-3),
            _record('X1', 2.0, 'predictive-p3', 2, 1e-3)]
    agg = aggregate(recs)
    a = agg[('X1', 2.0, 'local', 'ideal')]
    assert a['n'] == 2 and a['e_max_paper'] == pytest.approx(2e-2) and a['deadline_misses'] == 2
    assert a['e_max'] == pytest.approx(4e-2) and a['e_max_worst'] == pytest.approx(6e-2)
    md = table1(agg, ['X1'], {'X1': [2.0]}, ('local', 'predictive-p3'))
    row = [ln for ln in md.splitlines() if ln.startswith('| 2 |')][0]
    assert cell(2e-2, 1.67e-2) == '2.00e-02 (1.67e-02)'
    assert '2.00e-02 (1.67e-02)' in row          # e_max local: ours (paper)
    assert '1.00e-03 (2.59e-04)' in row          # e_max p = 3
    assert '0.500 (0.964)' in row                # s_mean p = 3
    assert '20 (64.5)' in row                    # ratio local / p3: 2e-2/1e-3, 1.67e-2/2.59e-4
    wr = whole_run_table(agg, ['X1'], {'X1': [2.0]}, ('local', 'predictive-p3'))
    row = [ln for ln in wr.splitlines() if ln.startswith('| X1 | 2 | Local |')][0]
    # seed 2 did not finish; whole-run e_max mean 4e-2, worst 6e-2; chatter 1 %
    assert '| 1/2 | 4.00e-02 | 6.00e-02 |' in row and '| 1.00 | 1.00 |' in row
    md2 = table2(aggregate([_record('X2', 0.8, 'local', 0, 0.1, 'mujoco')]))
    row2 = [ln for ln in md2.splitlines() if ln.startswith('| 2d |')][0]
    assert '1.00e-01 (1.53e-01)' in row2 and 'n/a (5.31e-03)' in row2


def test_paper_comparison_rows_and_misses():
    # X1 at 2 s; the paper: local z 1.33, p = 3 e_max 2.59e-4, s_mean 0.964, z 1.39 (margin 0.06)
    loc = dict(_record('X1', 2.0, 'local', 1, 1e-2), z_elb_mean=1.30)
    good = dict(_record('X1', 2.0, 'predictive-p3', 1, 1.295e-4), s_mean=0.920,
                z_elb_mean=1.345)
    agg = aggregate([loc, good])
    md = paper_comparison(agg, ['X1'], {'X1': [2.0]}, ('local', 'predictive-p3'))
    row = [ln for ln in md.splitlines() if ln.startswith('| X1 | 2 | p = 3 |')][0]
    # e_max 1.295e-4 / 2.59e-4 = 0.5; s_mean 0.920 - 0.964 = -0.044 (within 0.05);
    # margin 0.045 against the paper's 0.06: a share of 0.75
    assert row == '| X1 | 2 | p = 3 | 0.5 | -0.044 | 0.045 (0.060) | 0.75 |'
    bad = dict(good, e_max_paper=5.18e-4, s_mean=0.900, z_elb_mean=1.325)
    md = paper_comparison(aggregate([loc, bad]), ['X1'], {'X1': [2.0]},
                          ('local', 'predictive-p3'))
    row = [ln for ln in md.splitlines() if ln.startswith('| X1 | 2 | p = 3 |')][0]
    assert row == '| X1 | 2 | p = 3 | 2 (miss) | -0.064 (miss) | 0.025 (0.060) | 0.417 (miss) |'
    # no local run: no margin, no miss claimed
    md = paper_comparison(aggregate([good]), ['X1'], {'X1': [2.0]}, ('local', 'predictive-p3'))
    assert '| n/a (0.060) | n/a |' in md
    # a path without paper values: no rows, no section
    other = [dict(r, path='square') for r in (loc, good)]
    assert paper_comparison(aggregate(other), ['square'], {'square': [2.0]}) == ''
    md = tables_markdown(other, ['square'], {'square': [2.0]}, ['local', 'predictive-p3'])
    assert 'Table I: local' in md and 'against the paper' not in md


def test_tables_markdown_sections():
    recs = [_record('X1', 2.0, m, 0, 1e-3) for m in ('local', 'predictive-p3')]
    recs.append(_record('X1', 2.0, 'local', 0, 1e-2, 'mujoco'))
    recs.append({'path': 'X1', 't_tot': 0.5, 'method': 'local', 'seed': 0, 'plant': 'ideal',
                 'error': 'SolverError: boom', 'file': None})
    md = tables_markdown(recs, ['X1'], {'X1': [0.5, 2.0]}, ['local', 'predictive-p3'])
    for title in ('Table I', 'Table II', 'Table III', 'Failed runs'):
        assert title in md
    assert 'SolverError: boom' in md
    assert '| 0.5 | n/a (1.17e-01)' in md
    assert 'Whole run' in md and '| X1 | 2 | p = 3 | ideal | 1/1 |' in md


def test_ik_overrides_are_parsed_and_validated():
    from predictive_ik.errors import ConfigError, PredictiveIKError
    from predictive_ik.evaluation.cli import parse_ik_overrides
    assert parse_ik_overrides(['preview=scaled', 'clik_gain=100']) == (
        ('preview', 'scaled'), ('clik_gain', 100))
    with pytest.raises(ConfigError, match='ik.preview'):
        parse_ik_overrides(['preview=sideways'])
    with pytest.raises(PredictiveIKError, match='FIELD=VALUE'):
        parse_ik_overrides(['no_such_field=1'])
