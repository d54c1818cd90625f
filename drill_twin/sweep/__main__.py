"""`python -m drill_twin.sweep SPEC.yaml [--out DIR] [--workers N | --scheduler ADDR] [--json]`."""
import sys

from drill_twin.sweep import main

if __name__ == '__main__':
    sys.exit(main())
