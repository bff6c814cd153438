"""The firesight learned-model file: an ONNX graph plus its metadata, validated on load.

A model file is an ONNX model whose ``metadata_props`` carry:

- ``firesight_format`` = :data:`FORMAT` (name/version of this contract; a model made for another
  version is refused);
- ``firesight_meta`` = JSON: ``classes`` (output channel names), ``stride`` (H and W of the input
  must be multiples of it; the runtime pads), ``output_scale`` (input size / output size),
  ``temperature`` (per class: calibrated probability = sigmoid(logit / T)), ``thresholds`` (per
  class, chosen on validation data), ``input_size`` (the crop size it was trained on, info only).

The graph takes ``image``: float32 N×3×H×W RGB in [0, 1] with dynamic H, W and gives ``logits``:
N×C×H/s×W/s. Everything wrong with a file is a :class:`ModelFileError` naming the file.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError

__all__ = ["FORMAT", "ModelFileError", "ModelInfo", "open_session", "onnx_session",
           "firesight_meta", "DEFAULT_MODEL", "PLUME_MODEL"]

FORMAT = "firesight-segmentation/1"
"""The metadata contract version this runtime reads."""

DEFAULT_MODEL = Path(__file__).with_name("fire_smoke.onnx")
"""The shipped model (package data)."""
PLUME_MODEL = Path(__file__).with_name("plume.onnx")
"""The shipped distant-plume smoke model (package data; ``firesight train plume``)."""


class ModelFileError(InputError):
    """A learned-model file is missing, truncated/corrupt, of another version or shape."""


@dataclass(frozen=True)
class ModelInfo:
    path: Path
    classes: tuple[str, ...]
    stride: int
    output_scale: int
    temperature: dict[str, float]
    thresholds: dict[str, float]
    input_size: int
    meta: dict


def onnx_session(p: Path, threads: int = 1, missing: str = "model file not found"):
    """The ONNX Runtime session (CPU, ``threads`` intra-op threads, sequential) of the file
    ``p``; a missing file (``missing`` says so) or one that is not a complete ONNX model
    (truncated, corrupt) is a :class:`ModelFileError` naming it."""
    import onnxruntime as ort

    if not p.is_file():
        raise ModelFileError(str(p), missing)
    so = ort.SessionOptions()
    so.intra_op_num_threads = threads
    so.inter_op_num_threads = 1
    so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    so.log_severity_level = 4
    try:
        return ort.InferenceSession(p.read_bytes(), so, providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises its own InvalidProtobuf, Fail, ...
        raise ModelFileError(str(p), "not a complete ONNX model (truncated or corrupt?): "
                             f"{type(exc).__name__}: {str(exc)[:160]}") from None


def firesight_meta(session, p: Path, fmt: str, hint: str) -> dict:
    """The parsed ``firesight_meta`` of a session whose ``firesight_format`` must be ``fmt``;
    otherwise a :class:`ModelFileError` naming the file ``p`` (``hint``: how to get a file of
    that format)."""
    props = session.get_modelmeta().custom_metadata_map
    got = props.get("firesight_format")
    if got is None:
        raise ModelFileError(str(p), "no firesight_format metadata: not a firesight model")
    if got != fmt:
        raise ModelFileError(str(p), f"model format {got!r}, this firesight reads {fmt!r} "
                             f"({hint})")
    try:
        meta = json.loads(props.get("firesight_meta", ""))
    except ValueError as exc:
        raise ModelFileError(str(p), f"malformed firesight_meta ({exc})") from None
    if not isinstance(meta, dict):
        raise ModelFileError(str(p), "malformed firesight_meta (not a JSON object)")
    return meta


def open_session(path: str | Path | None = None, threads: int = 1):
    """Validate the model file at ``path`` (default: the shipped model) and open its ONNX
    Runtime session; returns ``(ModelInfo, session)``.

    Raises :class:`ModelFileError` (naming the file) when it does not exist, is not a complete
    ONNX model (truncated, corrupt), lacks or has another ``firesight_format``, or its input is
    not ``N×3×H×W`` with dynamic H, W, or its output channels do not match the classes.
    """
    p = Path(path) if path is not None else DEFAULT_MODEL
    session = onnx_session(p, threads)
    meta = firesight_meta(session, p, FORMAT, "retrain with `firesight train detector` or "
                          "upgrade firesight")
    try:
        classes = tuple(str(c) for c in meta["classes"])
        stride = int(meta["stride"])
        scale = int(meta["output_scale"])
        temperature = {c: float(meta["temperature"][c]) for c in classes}
        thresholds = {c: float(meta["thresholds"][c]) for c in classes}
    except (ValueError, KeyError, TypeError) as exc:
        raise ModelFileError(str(p), f"malformed firesight_meta ({exc})") from None
    inputs, outputs = session.get_inputs(), session.get_outputs()
    if len(inputs) != 1 or len(outputs) != 1:
        raise ModelFileError(str(p), f"expected one input and one output, got {len(inputs)} "
                             f"and {len(outputs)}")
    shape = [d if isinstance(d, int) else None for d in inputs[0].shape]
    if len(shape) != 4 or shape[1] != 3:
        raise ModelFileError(str(p), f"input {inputs[0].name!r} has shape {inputs[0].shape}; "
                             "expected N×3×H×W (RGB)")
    if shape[2] is not None or shape[3] is not None:
        raise ModelFileError(str(p), f"input size fixed to {inputs[0].shape[2]}×"
                             f"{inputs[0].shape[3]}; firesight needs a model with dynamic "
                             "height and width")
    oshape = [d if isinstance(d, int) else None for d in outputs[0].shape]
    if len(oshape) != 4 or oshape[1] != len(classes):
        raise ModelFileError(str(p), f"output shape {outputs[0].shape} does not give one map "
                             f"per class {list(classes)}")
    if stride < 1 or scale < 1 or any(t <= 0 for t in temperature.values()):
        raise ModelFileError(str(p), "stride, output_scale and temperatures must be positive")
    info = ModelInfo(p, classes, stride, scale, temperature, thresholds,
                     int(meta.get("input_size", 0)), meta)
    return info, session
