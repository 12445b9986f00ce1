"""The demo (``./scripts/demo``): grows with the package; see README."""
import sys


def main(argv=None) -> int:
    """Entry point of predictive-ik-demo."""
    print('predictive_ik demo: not yet assembled', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
