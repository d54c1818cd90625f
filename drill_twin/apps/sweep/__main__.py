"""``python -m drill_twin.apps.sweep SPEC.yaml [--out DIR] [--workers N | --scheduler ADDR]``."""
import sys

from drill_twin.apps.sweep import main

if __name__ == '__main__':
    sys.exit(main())
