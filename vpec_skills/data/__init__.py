"""Recorded data: the VPEC sequence format (reader and writer)."""

from vpec_skills.data.sequence import (
    SENSEL_PITCH,
    SENSEL_SHAPE,
    CameraCalibration,
    SequenceReader,
    SequenceWriter,
    counts_to_kpa,
    find_sequences,
    homography_from_pose,
    is_sequence,
    kpa_to_counts,
    sensel_to_surface,
)

__all__ = [
    "SENSEL_PITCH",
    "SENSEL_SHAPE",
    "CameraCalibration",
    "SequenceReader",
    "SequenceWriter",
    "counts_to_kpa",
    "find_sequences",
    "homography_from_pose",
    "is_sequence",
    "kpa_to_counts",
    "sensel_to_surface",
]
