"""Run many RunSpecs in worker processes, with a plain-text progress bar on stderr.

Each worker builds its own configuration, kinematics and controllers (nothing is shared), runs
a spec, writes ``runs/<id>.npz`` itself and sends back only its results.json record.
``results.json`` is rewritten after every finished run, so an interrupted sweep keeps what it
has done.
"""
import json
import multiprocessing as mp
import os
from pathlib import Path
import sys
import time
from typing import Callable, List, Optional, Sequence, TextIO

from predictive_ik.evaluation.experiment import METHODS, run_and_save, RunSpec

#: Width of the progress bar [characters].
BAR_WIDTH = 30
_COST_RANK = {m: i for i, m in enumerate(('predictive-p5', 'predictive-p3-r3',
                                          'predictive-p3', 'local'))}


def _cost_order(specs: Sequence[RunSpec]) -> List[RunSpec]:
    """Longest runs first (small T_tot scale most, then the larger QPs), for load balance."""
    return sorted(specs, key=lambda s: (s.t_tot, _COST_RANK.get(s.method, len(METHODS))))


def _hms(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f'{h}:{m:02d}:{s:02d}' if h else f'{m}:{s:02d}'


class Progress:
    """``[#####.....] k/N runs, e errors, elapsed, eta`` rewritten in place on a stream."""

    def __init__(self, total: int, stream: Optional[TextIO] = None):
        self.total, self.done, self.errors = total, 0, 0
        self.stream = sys.stderr if stream is None else stream
        self.t0 = time.monotonic()

    def line(self) -> str:
        """Return the current progress line, without a carriage return."""
        frac = self.done / self.total if self.total else 1.0
        fill = int(round(BAR_WIDTH * frac))
        elapsed = time.monotonic() - self.t0
        eta = elapsed / self.done * (self.total - self.done) if self.done else float('nan')
        eta_s = _hms(eta) if self.done else '?'
        return (f'[{"#" * fill}{"." * (BAR_WIDTH - fill)}] {self.done}/{self.total} runs, '
                f'{self.errors} errors, elapsed {_hms(elapsed)}, eta {eta_s}')

    def update(self, record: dict) -> None:
        """Count a finished run and redraw."""
        self.done += 1
        self.errors += bool(record.get('error'))
        self.stream.write('\r' + self.line())
        self.stream.flush()

    def close(self) -> None:
        """End the progress line."""
        self.stream.write('\n')
        self.stream.flush()

    @property
    def elapsed(self) -> float:
        """Wall time since the start [s]."""
        return time.monotonic() - self.t0


def write_results(records: Sequence[dict], out_dir) -> Path:
    """``out_dir/results.json``, sorted by path, T_tot, method, seed, plant, formulation."""
    out = Path(out_dir) / 'results.json'
    rows = sorted(records, key=lambda r: (r['path'], r['t_tot'], r['method'], r['seed'],
                                          r['plant'], r.get('formulation') or ''))
    tmp = out.with_suffix('.json.tmp')
    tmp.write_text(json.dumps(rows, indent=1))
    os.replace(tmp, out)
    return out


#: Names of the scheduling policies in :func:`timing_context`.
_POLICIES = {os.SCHED_OTHER: 'SCHED_OTHER', os.SCHED_FIFO: 'SCHED_FIFO', os.SCHED_RR: 'SCHED_RR',
             os.SCHED_BATCH: 'SCHED_BATCH', os.SCHED_IDLE: 'SCHED_IDLE'}


def timing_context(jobs: int) -> str:
    """How this process's step times are taken, e.g. ``'SCHED_FIFO 40, 1 CPU, 1 job'``.

    The step times of Table III depend on it more than on any change of the code: the policy
    and priority of the process, the CPUs it may use and the runs going on beside it.
    """
    policy = os.sched_getscheduler(0)
    priority = os.sched_getparam(0).sched_priority
    name = _POLICIES.get(policy, f'policy {policy}') + (f' {priority}' if priority else '')
    cpus = len(os.sched_getaffinity(0))
    return f'{name}, {cpus} CPU{"s" * (cpus != 1)}, {jobs} job{"s" * (jobs != 1)}'


def _worker(args):
    spec, runs_dir, jobs = args
    record = run_and_save(spec, runs_dir)
    record['timing'] = timing_context(jobs) + (', paced at T' if spec.paced else '')
    return record


def run_specs(specs: Sequence[RunSpec], out_dir, jobs: Optional[int] = None,
              progress: bool = True, on_record: Optional[Callable[[dict], None]] = None,
              previous: Sequence[dict] = ()) -> List[dict]:
    """Run all specs into out_dir (``runs/*.npz``, ``results.json``); returns the records.

    Args:
        specs: the runs.
        out_dir: output folder (created).
        jobs: worker processes (default ``os.cpu_count()``); 1 runs in this process.
        progress: draw the progress bar on stderr.
        on_record: called with each finished record.
        previous: records kept in results.json besides the new ones.
    """
    out_dir = Path(out_dir)
    runs_dir = out_dir / 'runs'
    runs_dir.mkdir(parents=True, exist_ok=True)
    jobs = (os.cpu_count() or 1) if jobs is None else max(1, int(jobs))
    ordered = _cost_order(specs)
    bar = Progress(len(ordered)) if progress else None
    records = list(previous)
    new: List[dict] = []

    def finish(rec: dict) -> None:
        new.append(rec)
        records.append(rec)
        write_results(records, out_dir)
        if bar is not None:
            bar.update(rec)
        if on_record is not None:
            on_record(rec)

    jobs = min(jobs, len(ordered)) or 1
    tasks = [(s, str(runs_dir), jobs) for s in ordered]
    if jobs == 1:
        for task in tasks:
            finish(_worker(task))
    else:
        method = 'fork' if 'fork' in mp.get_all_start_methods() else 'spawn'
        with mp.get_context(method).Pool(jobs, maxtasksperchild=8) as pool:
            for rec in pool.imap_unordered(_worker, tasks):
                finish(rec)
    if bar is not None:
        bar.close()
    if not tasks:
        write_results(records, out_dir)
    return new
