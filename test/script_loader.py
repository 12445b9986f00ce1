"""Load a script of the repository (scripts/, docs/experiments/) as a module, by its path."""
import importlib.util
from pathlib import Path

#: the repository's root (this file is in test/)
ROOT = Path(__file__).resolve().parents[1]


def load_script(relative: str):
    """Execute ROOT / relative (e.g. 'docs/experiments/elbow_bound.py') and return it."""
    path = ROOT / relative
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
