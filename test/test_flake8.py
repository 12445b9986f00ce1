"""Style: ament flake8 settings (setup.cfg) over the package, scripts and tests."""
from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parent.parent


def test_flake8_is_clean():
    targets = ['predictive_ik', 'test', 'setup.py'] + sorted(
        str(p.relative_to(ROOT)) for p in (ROOT / 'scripts').glob('*.py'))
    result = subprocess.run([sys.executable, '-m', 'flake8', *targets], cwd=ROOT,
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-2000:]
