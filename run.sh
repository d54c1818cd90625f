#!/usr/bin/env bash
# Run the twin. Without arguments: the main job. With arguments: any drill-twin subcommand,
# e.g. ./run.sh modes, ./run.sh simulate --model M1 --duration 60.
source "$(dirname "$0")/scripts/venv.sh"
cd "$root"
if [ $# -eq 0 ]; then
    exec drill-twin simulate
fi
exec drill-twin "$@"
