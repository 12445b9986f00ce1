"""Run the evaluation or the path-set script with the core patched by an experiment.

The experiments of this folder that change the core (``preview_rate.py``,
``elbow_feedback.py``) share this entry point: ``SCRIPT ARG {eval|pathset} ARGS...`` patches
the core with ARG, runs ``predictive-ik-eval`` or ``scripts/evaluate_pathset.py`` with ARGS
(their worker processes fork and keep the patch), and unpatches.
"""
from pathlib import Path
import runpy
import sys

ROOT = Path(__file__).resolve().parents[2]


def run_patched(argv, patch, unpatch, usage: str) -> int:
    """Patch with argv[0], run the command argv[1] with argv[2:], unpatch; 2 on bad usage."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if len(argv) < 2 or argv[1] not in ('eval', 'pathset'):
        print(usage, file=sys.stderr)
        return 2
    patch(argv[0])
    try:
        if argv[1] == 'eval':
            from predictive_ik.evaluation.cli import main as eval_main
            return eval_main(argv[2:])
        script = runpy.run_path(str(ROOT / 'scripts' / 'evaluate_pathset.py'))
        return script['main'](argv[2:])
    finally:
        unpatch()
