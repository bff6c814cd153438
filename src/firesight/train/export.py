"""Export a trained :class:`~firesight.train.model.FireSmokeNet` to a firesight ONNX model file.

The file carries the metadata :mod:`firesight.learned.model_file` validates (format version,
classes, stride, output scale, temperatures, thresholds). :func:`max_export_error` compares the
ONNX Runtime output with PyTorch's on random input (the test requires ≤ 1e-4).
"""

from __future__ import annotations

import io
import json
import warnings
from pathlib import Path

import numpy as np
import torch

from ..learned.model_file import FORMAT
from .model import CLASSES, STRIDE, FireSmokeNet

__all__ = ["export_onnx", "max_export_error", "onnx_bytes", "with_metadata"]

OPSET = 17


def onnx_bytes(model: FireSmokeNet, meta: dict) -> bytes:
    """The ONNX serialisation of ``model`` (eval mode) with firesight metadata."""
    import onnx

    model.eval()
    x = torch.rand(1, 3, 2 * STRIDE, 3 * STRIDE)
    buf = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(model, (x,), buf, input_names=["image"], output_names=["logits"],
                          dynamic_axes={"image": {0: "n", 2: "height", 3: "width"},
                                        "logits": {0: "n", 2: "out_height", 3: "out_width"}},
                          opset_version=OPSET, dynamo=False)
    m = onnx.load_from_string(buf.getvalue())
    full = {"classes": list(CLASSES), "stride": STRIDE, "output_scale": 2, **meta}
    return with_metadata(m, FORMAT, full, "firesight train")


def with_metadata(m, fmt: str, meta: dict, producer: str) -> bytes:
    """The serialised ONNX model ``m`` with firesight's ``firesight_format`` = ``fmt`` and
    ``firesight_meta`` = ``meta`` (JSON), checked by the ONNX checker."""
    import onnx

    for k, v in (("firesight_format", fmt), ("firesight_meta", json.dumps(meta))):
        p = m.metadata_props.add()
        p.key, p.value = k, v
    m.producer_name = producer
    onnx.checker.check_model(m)
    return m.SerializeToString()


def export_onnx(model: FireSmokeNet, path: Path, meta: dict) -> Path:
    """Write ``model`` to ``path`` (atomically) with ``meta`` merged into ``firesight_meta``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".partial")
    tmp.write_bytes(onnx_bytes(model, meta))
    tmp.replace(path)
    return path


def max_export_error(model: FireSmokeNet, path: Path, shape: tuple[int, int] = (96, 160),
                     seed: int = 0) -> float:
    """max |ONNX Runtime − PyTorch| of the logits on one random input of ``shape``."""
    import onnxruntime as ort

    g = torch.Generator().manual_seed(seed)
    x = torch.rand(1, 3, *shape, generator=g)
    model.eval()
    with torch.no_grad():
        ref = model(x).numpy()
    so = ort.SessionOptions()
    so.intra_op_num_threads = 1
    s = ort.InferenceSession(Path(path).read_bytes(), so, providers=["CPUExecutionProvider"])
    out = s.run(None, {"image": x.numpy()})[0]
    return float(np.abs(out - ref).max())
