#!/usr/bin/env bash
# The main job: set up (idempotently), then run the live demo: the rig simulator drives
# the whole suite over CAN (slcan on a pty) for about 20 s, everything is recorded to a
# bag in bags/demo_<UTC time>/bag, and the run report (real-time factor, regimes and
# verdicts over speed, the controller's effect) and the model-versus-rig validation of
# that bag are written beside it (README.md, "The main job").
# Extra arguments replace the default CLI arguments:
#   bash tools/main.sh
#   bash tools/main.sh up --profile suite --duration 30 --report
#   bash tools/main.sh simulate gear_pair --duration 200 --discard 100
set -euo pipefail
REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${GEAR_DYNAMICS_VENV:-$REPO/.venv}"

bash "$REPO/tools/setup.sh"

export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
unset ROS_LOCALHOST_ONLY ROS_STATIC_PEERS
unset _ROS_WHEELS_BOOTSTRAP_COMPLETE  # let the venv set its own library path
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(shuf -i 1-101 -n 1)}"

cd "$REPO"
if [ "$#" -eq 0 ]; then
    set -- up --profile demo --report
fi
exec "$VENV/bin/gear-dynamics" "$@"
