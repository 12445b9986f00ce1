"""The paper's published numbers (Tables I-III), packaged as data/paper_results.json."""
import json
from pathlib import Path
from typing import Dict, Optional, Tuple

PAPER_RESULTS_FILE = Path(__file__).resolve().parent / 'data' / 'paper_results.json'
#: Our method names -> the json's method keys.
PAPER_METHOD_KEY = {'local': 'local', 'predictive-p3': 'predictive_p3',
                    'predictive-p5': 'predictive_p5'}
#: Table II / Fig. 2 cases: label -> (path, T_tot [s]).
TABLE2_CASES: Dict[str, Tuple[str, float]] = {
    '2a': ('X1', 2.0), '2b': ('X1', 0.5), '2c': ('X2', 1.6), '2d': ('X2', 0.8)}
TABLE2_METHODS = ('local', 'predictive-p3')

_CACHE: Dict[str, dict] = {}


def paper_results() -> dict:
    """Return the parsed json (cached)."""
    if 'data' not in _CACHE:
        _CACHE['data'] = json.loads(PAPER_RESULTS_FILE.read_text())
    return _CACHE['data']


def _t_key(table: dict, t_tot: float) -> Optional[str]:
    for key in table:
        try:
            if abs(float(key) - t_tot) < 1e-9:
                return key
        except ValueError:
            continue
    return None


def paper_table1(path: str, t_tot: float, method: str) -> Optional[dict]:
    """Table I values {e_max, e_mean, s_mean, z_elb_mean} of a case, or None if not in it."""
    t1 = paper_results()['table_1']
    key = PAPER_METHOD_KEY.get(method)
    rows = t1.get(path.upper())
    if key is None or rows is None:
        return None
    tk = _t_key(rows, t_tot)
    if tk is None or key not in rows[tk]:
        return None
    return dict(zip(t1['columns'], rows[tk][key]))


def paper_table2(label: str, method: str) -> Optional[dict]:
    """Table II values {e_max, e_mean, s_mean} of case label ('2a'..'2d'), or None."""
    t2 = paper_results()['table_2_closed_loop_sim']
    key = PAPER_METHOD_KEY.get(method)
    for name, row in t2.items():
        if name.startswith(label + '_') and isinstance(row, dict) and key in row:
            return dict(zip(t2['columns'], row[key]))
    return None


def paper_table3(method: str) -> Optional[dict]:
    """Table III values {t_max, t_mean} [s] of a method, or None."""
    t3 = paper_results()['table_3_compute_time_X1']
    key = PAPER_METHOD_KEY.get(method)
    if key not in t3:
        return None
    return dict(zip(t3['columns'], t3[key]))
