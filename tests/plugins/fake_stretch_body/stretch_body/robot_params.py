# ruff: noqa: RUF012 - mirrors stretch_body's own names and style
"""Loads the robot's parameters at import, as stretch_body does: reads HELLO_FLEET_PATH and
HELLO_FLEET_ID (a KeyError when unset) and calls sys.exit(1) when the YAML files are missing."""

from __future__ import annotations

import os
import sys

import yaml

from stretch_body import hello_utils as hu

_fleet_dir = hu.get_fleet_directory()
_config = _fleet_dir + 'stretch_configuration_params.yaml'
_user = _fleet_dir + 'stretch_user_params.yaml'
if not (os.path.isfile(_config) and os.path.isfile(_user)):
    print('Please run tool RE1_migrate_params.py before continuing. For more details, see '
          'https://forum.hello-robot.com/t/425')
    sys.exit(1)

with open(_config) as _f:
    _cfg = yaml.safe_load(_f) or {}

MODEL_NAME = str((_cfg.get('robot') or {}).get('model_name', 'SE3'))


class RobotParams:
    """Nominal + configuration + user parameters (only what the fake needs)."""

    _robot = {'model_name': MODEL_NAME, 'serial_no': 'stretch-se3-fake', 'batch_name': 'fake',
              'tool': 'eoa_wrist_dw3_tool_sg3'}

    @staticmethod
    def get_params():
        return [], {'robot': dict(RobotParams._robot)}
