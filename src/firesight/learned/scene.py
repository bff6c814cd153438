"""The scene encoder of the still-image fire verifier (ONNX Runtime; ``firesight train
scene-encoder`` writes it, :mod:`firesight.train.scene` says what it is).

:class:`SceneEncoder` turns a frame into a :data:`DIMS`-d vector (the frame resized to
:data:`SIDE` × :data:`SIDE`); a verifier with scene features (:class:`SceneProjection`, part of
its file) projects that vector onto its principal components, fitted on its training pieces,
and the trees read the projection next to the piece features. Everything wrong with the file
is a :class:`~firesight.learned.model_file.ModelFileError` naming it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from .model_file import ModelFileError, firesight_meta, onnx_session

__all__ = ["FORMAT", "SIDE", "DIMS", "DEFAULT_SCENE", "SceneEncoder", "SceneProjection",
           "load_scene_encoder"]

FORMAT = "firesight-scene/1"
SIDE = 224
"""Input side (px): the frame is resized to SIDE × SIDE (the ImageNet training size)."""
DIMS = 192
DEFAULT_SCENE = Path(__file__).with_name("scene.onnx")
"""The shipped scene encoder (package data)."""


class SceneEncoder:
    """A validated scene-encoder file and its ONNX Runtime session (module doc)."""

    def __init__(self, path: str | Path | None = None, threads: int = 1):
        p = Path(path) if path else DEFAULT_SCENE
        self.session = onnx_session(p, threads, "scene encoder file not found (`firesight "
                                    "train scene-encoder` writes it)")
        self.meta = firesight_meta(self.session, p, FORMAT,
                                   "write one with `firesight train scene-encoder`")
        try:
            side, dims = int(self.meta["side"]), int(self.meta["dims"])
        except (ValueError, KeyError, TypeError) as exc:
            raise ModelFileError(str(p), f"malformed firesight_meta ({exc})") from None
        if (side, dims) != (SIDE, DIMS):
            raise ModelFileError(str(p), f"input side {side} and {dims} dims; this firesight "
                                 f"reads {SIDE} and {DIMS}")
        self.path = p

    def encode(self, rgb: np.ndarray) -> np.ndarray:
        """The frame's scene vector (float32, :data:`DIMS`); ``rgb`` uint8 H×W×3."""
        small = cv2.resize(rgb, (SIDE, SIDE), interpolation=cv2.INTER_AREA)
        x = (small.astype(np.float32) / 255.0).transpose(2, 0, 1)[None]
        return self.session.run(None, {"image": np.ascontiguousarray(x)})[0][0]


@functools.lru_cache(maxsize=4)
def load_scene_encoder(path: str = "") -> SceneEncoder:
    """The scene encoder at ``path`` (empty: the shipped one), opened once per process."""
    return SceneEncoder(path or None)


@dataclass(frozen=True, eq=False)
class SceneProjection:
    """A verifier's principal components of the scene vector: ``(v − mean) @ components.T``."""

    mean: np.ndarray  # (DIMS,)
    components: np.ndarray  # (k, DIMS)
    encoder: str = ""  # the encoder file's name (package data) or path
    encoder_sha256: str = ""

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f"scene_{i:02d}" for i in range(len(self.components)))

    def project(self, v: np.ndarray) -> np.ndarray:
        return ((np.asarray(v, np.float64) - self.mean) @ self.components.T).astype(np.float32)

    def to_json(self) -> dict:
        return {"mean": [round(float(x), 7) for x in self.mean],
                "components": [[round(float(x), 7) for x in r] for r in self.components],
                "encoder": self.encoder, "encoder_sha256": self.encoder_sha256}

    @classmethod
    def from_json(cls, d: dict, path: str = "") -> SceneProjection:
        mean = np.asarray(d["mean"], np.float64)
        comps = np.asarray(d["components"], np.float64)
        if mean.shape != (DIMS,) or comps.ndim != 2 or comps.shape[1] != DIMS:
            raise ModelFileError(path or "fire verifier", f"scene projection of shape "
                                 f"{mean.shape} / {comps.shape}; expected ({DIMS},) / (k, {DIMS})")
        return cls(mean, comps, str(d.get("encoder", "")), str(d.get("encoder_sha256", "")))
