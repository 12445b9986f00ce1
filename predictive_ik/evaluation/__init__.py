"""predictive_ik.evaluation: offline runs, metrics, Tables I-III and Figs. 2-4 (no rclpy).

Command line: ``predictive-ik-eval`` (:mod:`predictive_ik.evaluation.cli`).
"""
from predictive_ik.evaluation.experiment import (DEFAULT_METHODS, expand_specs,
                                                 load_eval_path_file, method_config, METHODS,
                                                 PAPER_FORMULATION, PathCase, perturbed_case,
                                                 resolve_path, run, run_and_save, RunResult,
                                                 RunSpec, save_run)
from predictive_ik.evaluation.metrics import (chatter_metrics, compute_metrics, LIMIT_TOL,
                                              limit_violation_ticks, METRIC_KEYS,
                                              motion_window, rest_tick)
from predictive_ik.evaluation.paper import (paper_results, paper_table1, paper_table2,
                                            paper_table3, TABLE2_CASES)
from predictive_ik.evaluation.sweep import run_specs, write_results
from predictive_ik.evaluation.tables import aggregate, table1, table2, table3, tables_markdown

__all__ = [
    'DEFAULT_METHODS', 'LIMIT_TOL', 'METHODS', 'METRIC_KEYS', 'PAPER_FORMULATION', 'PathCase',
    'RunResult', 'RunSpec', 'TABLE2_CASES', 'aggregate', 'chatter_metrics', 'compute_metrics',
    'expand_specs', 'limit_violation_ticks', 'load_eval_path_file', 'method_config',
    'motion_window', 'paper_results', 'paper_table1', 'paper_table2', 'paper_table3',
    'perturbed_case', 'resolve_path', 'rest_tick', 'run', 'run_and_save', 'run_specs',
    'save_run', 'table1', 'table2', 'table3', 'tables_markdown', 'write_results',
]
