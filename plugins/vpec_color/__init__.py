"""The ``color`` object detector plugin (``detectors:color``): HSV colour thresholds."""

from vpec_color.detector import PRESETS, ColorDetector

__all__ = ["PRESETS", "ColorDetector"]
