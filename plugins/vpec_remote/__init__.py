"""vpec_remote: run a pressure estimator on another computer, over ZeroMQ.

On the GPU computer: ``vpec serve estimator --estimator vpecnet --model tendon
--bind tcp://0.0.0.0:5555``. On the robot: ``load_estimator("remote",
address="tcp://gpu-box:5555", timeout=0.2)``, used like any estimator. Messages are a versioned
JSON header plus raw array bytes (:mod:`vpec_remote.protocol`); nothing is unpickled.
"""
