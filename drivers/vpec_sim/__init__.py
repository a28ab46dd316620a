"""vpec_sim: a lock-step MuJoCo world with a Stretch-like robot and soft grippers.

Usage::

    from vpec_skills.registry import load_driver, load_camera, load_estimator
    drv = load_driver("sim", scene="tendon_sensor", seed=0)   # or gripper="pneumatic"
    cam = load_camera("sim", driver=drv, view=0)              # 480 x 384, 4 rig views (0-3)
    est = load_estimator("oracle", driver=drv, camera=cam)    # ground truth warped into the frame
    drv.move_by("lift", -0.045)        # non-blocking; m, rad; gripper = aperture in m
    frame = cam.read()                 # advances the world one tick (1 / control_rate s)
    pimg = est.estimate(frame)         # PressureImage (Pa), pimg.force in N
    drv.wait_until_idle(5.0)           # advances simulated time until motion ends
    gt = drv.ground_truth()            # force, SensorFrame pressure, fingertips, objects, held
    drv.state().faults                 # e.g. {"lift:effort_limit"} after pressing too hard

Time only moves when a camera is read or the driver is told to wait/step (``drv.step(n)``,
``drv.advance(s)``), so runs are deterministic for a seed. Presets: tendon_sensor, tendon_table,
pneumatic_sensor, pneumatic_table, grasp_penny, grasp_objects (``vpec_sim.scene.presets()``);
scene files are YAML (see docs/simulation.md). Sim-only helpers: ``drv.world.set_object_pose``,
``drv.reset(seed)``, ``drv.set_speed``, ``drv.runstop()``, ``drv.clear_faults()``,
``drv.press_until(force_n)``, ``drv.world.fingertip_deflection(...)``,
``drv.world.wide_pressure()``; ``SimSensor(drv, rate=100.0)`` for a sensor on its own clock.
Thin objects (1 mm) need a light (about 1.5 N), slow (``set_speed("gripper", 0.03)``) pinch.
Surface frame: origin at the sensor's (row 0, col 0) corner, x along the 185-taxel side, y along
the 105-taxel side, z = 0 on the pressed surface; the same frame on a plain table.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

__all__ = ["SENSOR_COLS", "SENSOR_PITCH", "SENSOR_ROWS", "presets"]

from vpec_sim.scene import SENSOR_COLS, SENSOR_PITCH, SENSOR_ROWS, presets
