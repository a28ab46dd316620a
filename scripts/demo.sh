#!/usr/bin/env bash
# Set up .venv if needed, then run the main job: the simulated penny grasp on the bundled model.
source "$(dirname "$0")/_env.sh"
exec vpec run grasp --driver sim --object penny --out runs/demo "$@"
