# Sourced by run.sh and test.sh: create or reuse .venv at the repository root, install the pinned
# requirements when they change, install drill_twin into it, and keep DDS on this host.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/.venv"
python="${PYTHON:-python3}"
started=$SECONDS
if [ ! -x "$venv/bin/python" ]; then
    echo "drill_twin: creating $venv (first run: a few minutes, most of it pip)" >&2
    "$python" -m venv "$venv"
fi
stamp="$venv/.drill_twin-stamp"
want="$(cat "$root"/requirements*.txt "$root/setup.py" | sha256sum | cut -c1-16)"
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
    echo "drill_twin: installing pinned requirements into $venv" >&2
    "$venv/bin/python" -m pip install -q --disable-pip-version-check \
        -r "$root/requirements-ros.txt" -r "$root/requirements.txt" \
        -r "$root/requirements-test.txt" 2>&1 | grep -v "^WARNING: Location" >&2 || true
    "$venv/bin/python" -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation \
        -e "$root" 2>&1 | grep -v "^WARNING: Location" >&2 || true
    "$venv/bin/python" -c "import drill_twin, rclpy, numba" || { echo "drill_twin: install failed" >&2; exit 1; }
    echo "$want" > "$stamp"
    echo "drill_twin: the venv took $(( SECONDS - started )) s; from now on it is reused" >&2
fi
export VIRTUAL_ENV="$venv"
# lib/drill_twin holds the console scripts, where `ros2 run` looks for them (setup.cfg script_dir)
export PATH="$venv/lib/drill_twin:$venv/bin:$PATH"
export AMENT_PREFIX_PATH="$venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 1 ))}"
