#!/usr/bin/env bash
# The README's first command: set everything up from a fresh clone, then run the synthetic scene through the live
# node and save pictures (demo_out/). Extra arguments go to python -m tmrp_ros.tools.demo (--help lists them).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup_venv.sh
VENV=${TMRP_VENV:-.venv}
# local-only ROS: the demo's processes discover each other on localhost and on their own domain id
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( (RANDOM % 90) + 5 ))}
exec "$VENV/bin/python" -m tmrp_ros.tools.demo "$@"
