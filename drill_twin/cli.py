"""The `drill-twin` command (placeholder while the subcommands land)."""
import sys


def main(argv=None) -> int:
    print('drill-twin: no subcommands yet', file=sys.stderr)
    return 2
