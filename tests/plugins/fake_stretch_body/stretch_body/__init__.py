"""A test double of Hello Robot's stretch_body 0.7.x: the modules, classes, methods and status
dicts that vpec_stretch uses, with the same names and signatures, recording every call.

Not the real library: motion is kinematic (a pushed command reaches its target at once), there is
no serial transport and no threads. Tests steer it through :mod:`stretch_body._fake`.
"""

__version__ = "0.7.31+fake"
