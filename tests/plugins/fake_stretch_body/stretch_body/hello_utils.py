"""Fleet helpers: where the robot's parameter YAML files live (HELLO_FLEET_PATH/HELLO_FLEET_ID)."""

from __future__ import annotations

import os


def get_fleet_id():
    return os.environ['HELLO_FLEET_ID']


def get_fleet_directory():
    return os.environ['HELLO_FLEET_PATH'] + '/' + get_fleet_id() + '/'
