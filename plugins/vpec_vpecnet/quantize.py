"""Static int8 quantisation of an exported VPEC-Net, by ONNX Runtime's quantiser.

Weights become int8 per output channel and activations uint8 per tensor, their ranges the
minimum and maximum seen on calibration crops. The graph keeps QuantizeLinear/DequantizeLinear
pairs (QDQ), which ONNX Runtime and OpenVINO fuse into integer convolutions. ``reduce_range``
keeps weights to 7 bits: CPUs without VNNI (AVX2 only) sum pairs of 8-bit products in 16 bits,
which full-range weights can saturate. The result is a different network from the float one,
so it has to be judged again (``vpec evaluate``, the loop), not assumed equal.
"""

from __future__ import annotations

import logging
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from vpec_skills.errors import InvalidInputError
from vpec_vpecnet.onnx_export import INPUT, import_optional, metadata_of, with_metadata

PRECISION_KEY = "precision"
"""The metadata entry naming an exported model's arithmetic: absent (float32) or ``int8``."""
INT8, FLOAT32 = "int8", "float32"


class _Crops:
    """ONNX Runtime's calibration reader over crops (N, 3, H, W), one crop per call."""

    def __init__(self, crops: npt.NDArray[np.float32]) -> None:
        self._it: Iterator[npt.NDArray[np.float32]] = iter(crops)

    def get_next(self) -> dict[str, npt.NDArray[np.float32]] | None:
        crop = next(self._it, None)
        return None if crop is None else {INPUT: crop[None]}


def quantize_int8(
    model: bytes, crops: npt.ArrayLike, reduce_range: bool = True
) -> bytes:
    """``model`` (float32 bytes from :mod:`vpec_vpecnet.onnx_export`) quantised to int8.

    Args:
        model: the exported float model; its metadata is kept, with :data:`PRECISION_KEY`
            and the number of calibration crops added.
        crops: normalised crops (N, 3, H, W) at the model's input size, from frames like
            those it will see (a campaign of the same gripper).
        reduce_range: 7-bit weights (see the module's note).

    Raises:
        InvalidInputError: no crops, crops of the wrong shape, or an already quantised model.
        BackendUnavailableError: ONNX Runtime is not installed.
    """
    meta = metadata_of(model)
    if precision(meta) != FLOAT32:
        raise InvalidInputError(f"the model is already {meta[PRECISION_KEY]}; quantise the "
                                "float export")
    x = np.ascontiguousarray(crops, dtype=np.float32)
    w, h = (int(v) for v in meta["input_size"])
    if x.ndim != 4 or x.shape[1:] != (3, h, w) or not len(x):
        raise InvalidInputError(
            f"calibration crops must be (N, 3, {h}, {w}) with N >= 1, got {x.shape}")
    if not np.isfinite(x).all():
        raise InvalidInputError("calibration crops hold NaN or infinite values")
    q: Any = import_optional("onnxruntime.quantization", "onnx")
    from onnxruntime.quantization.shape_inference import quant_pre_process

    with tempfile.TemporaryDirectory(prefix="vpec-int8-") as tmp:
        src, pre, out = (Path(tmp) / f"{n}.onnx" for n in ("float", "pre", "int8"))
        src.write_bytes(model)
        quiet = logging.root.manager.disable
        logging.disable(logging.WARNING)
        try:
            quant_pre_process(str(src), str(pre), skip_symbolic_shape=True)
            q.quantize_static(
                str(pre), str(out), _Crops(x), quant_format=q.QuantFormat.QDQ,
                activation_type=q.QuantType.QUInt8, weight_type=q.QuantType.QInt8,
                per_channel=True, reduce_range=reduce_range,
                calibrate_method=q.CalibrationMethod.MinMax,
            )
        finally:
            logging.disable(quiet)
        data = out.read_bytes()
    return with_metadata(data, {**meta, PRECISION_KEY: INT8, "calibration_frames": len(x),
                                "reduce_range": bool(reduce_range)})


def calibration_crops(
    campaigns: list[str], gripper: str, input_size: tuple[int, int], frames: int = 64,
    show_progress: bool = True,
) -> npt.NDArray[np.float32]:
    """Up to ``frames`` normalised crops (N, 3, H, W), evenly spread over the train splits of
    ``campaigns`` (from ``vpec data synth``), the gripper's sequences only.

    Raises:
        InvalidInputError: ``frames`` below 1, or no train sequence of ``gripper``.
    """
    from vpec_skills.utils import progress
    from vpec_vpecnet.dataset import PressureCrops, split_sequences
    from vpec_vpecnet.evaluate import frame_indices

    if frames < 1:
        raise InvalidInputError(f"calibration frames must be at least 1, got {frames}")
    seqs = [q for c in campaigns for q in split_sequences(c, "train", gripper)]
    if not seqs:
        raise InvalidInputError(
            f"no {gripper} train sequences in {', '.join(campaigns)}: record a campaign with "
            f"`vpec data synth --gripper {gripper}` for calibration")
    ds = PressureCrops(seqs, input_size, gripper=gripper, augment=None)
    idx = frame_indices(len(ds), frames)
    bar = progress(total=len(idx), desc="calibration frames", unit="frame",
                   disable=None if show_progress else True)
    crops = []
    for i in idx:
        crops.append(ds.raw(int(i))[0].numpy())
        bar.update(1)
    bar.close()
    return np.stack(crops).astype(np.float32)


def precision(meta: dict[str, Any]) -> str:
    """The arithmetic an exported model's metadata names: ``float32`` or ``int8``."""
    return str(meta.get(PRECISION_KEY, FLOAT32))
