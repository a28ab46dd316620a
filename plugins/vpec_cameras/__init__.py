"""Real cameras for vpec-skills: ``opencv`` (devices, URLs, video files, image folders) and
``realsense`` (Intel RealSense through pyrealsense2)."""

from vpec_cameras.opencv_camera import OpenCVCamera
from vpec_cameras.realsense_camera import RealSenseCamera

__all__ = ["OpenCVCamera", "RealSenseCamera"]
