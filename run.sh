#!/usr/bin/env bash
# Run the twin. Without arguments: the main job. With arguments: any drill-twin subcommand,
# e.g. ./run.sh modes, ./run.sh simulate --model M1 --duration 60. The main job is the live twin
# (simulator, controller, recorder nodes) for 60 s of simulated drilling in real time.
source "$(dirname "$0")/scripts/venv.sh"
cd "$root"
if [ $# -eq 0 ]; then
    exec drill-twin live
fi
exec drill-twin "$@"
