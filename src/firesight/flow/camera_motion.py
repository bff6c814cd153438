"""The camera's own motion between two frames as an affine flow, from tracked corner features.

``visible-plus`` removes the camera's motion from the previous frame's mass before the OMT flow
(:func:`~firesight.flow.motion_rule.compensate`). The thesis's camera estimate is a Horn–Schunck
flow on a coarse pyramid level (:func:`~firesight.flow.motion_rule.fit_affine_flow` fits an affine
model to it); HS linearises brightness constancy, so it underestimates displacements beyond about
one pixel of its level — a UAV turning or a hand-held pan moves the image 5–20 px per frame.
:func:`fit_affine_features` is the standard video-stabilisation estimate instead (this project's
choice, not the thesis's): Shi–Tomasi corners of the previous frame, tracked by OpenCV's
pyramidal Lucas–Kanade, and an affine model fitted with RANSAC, so a moving fire or another
moving object is an outlier rather than a bias.

The result uses the convention of :func:`~firesight.flow.motion_rule.fit_affine_flow`: the 2×3
``[A | c]`` of the flow ``u(x) = A·x + c`` at the *current* frame's pixel ``x`` (full-resolution
pixel centres at integer coordinates), the scene point seen at ``x`` having been at ``x − u(x)``.

:func:`fit_homography_features` fits a homography to the same tracked corners instead
(``camera_model = "homography"``): the 3×3 ``M`` with ``x_prev ~ M·[x; 1]``. A camera over flat
ground (a UAV at altitude) maps one frame onto the next exactly by a homography; when the vehicle
pitches and rolls, the perspective terms an affine model lacks reach tens of pixels at the frame
edges (docs/notes/motion.md, "Static fire-coloured objects under UAV motion").
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import InputError
from .motion_rule import affine_map

__all__ = ["CameraFit", "FrameShift", "SHIFT_CORNERS", "SHIFT_MIN_PX", "SHIFT_SIDE",
           "fit_affine_features", "fit_homography_features", "fit_shift_features", "affine_map"]


@dataclass(frozen=True)
class CameraFit:
    """A feature-based camera model: ``affine`` (2×3 ``[A | c]``, full-resolution px/frame),
    ``tracked`` corners followed into the current frame and the RANSAC ``inliers`` among them.
    ``affine`` is None when too few corners were tracked or RANSAC found no model.

    ``homography`` (:func:`fit_homography_features` only): the 3×3 map current → previous
    full-resolution pixel, ``x_prev ~ H·[x; 1]``, or None. ``residual``: the median distance
    between the model's and the tracked previous position over the RANSAC inliers
    (full-resolution px; NaN without a model) — the registration error level of the fit."""

    affine: np.ndarray | None
    tracked: int
    inliers: int
    homography: np.ndarray | None = None
    residual: float = float("nan")

    @property
    def map(self) -> np.ndarray | None:
        """The model as a 3×3 map current → previous pixel (either kind), or None."""
        if self.homography is not None:
            return self.homography
        return None if self.affine is None else affine_map(self.affine)


def fit_affine_features(
    previous: np.ndarray,
    current: np.ndarray,
    max_corners: int = 300,
    max_side: int = 400,
    min_points: int = 12,
    ransac_px: float = 1.0,
    cache: dict | None = None,
) -> CameraFit:
    """Affine camera flow between two grey frames (uint8 or float in [0, 1]) from corners.

    Both frames are first resized so their longer side is at most ``max_side`` px (corners and
    tracking there, the model returned in full-resolution px); ``ransac_px`` is the RANSAC
    reprojection threshold at that size. Fewer than ``min_points`` tracked corners or RANSAC
    inliers give ``affine = None`` (a textureless or blurred view): the caller falls back to
    another estimate.

    ``cache``: a dict the caller keeps between calls on consecutive frames of one stream (a
    pure speed-up, the same result): the working-size image of ``current`` is kept in it and
    reused when the next call's ``previous`` is that same array object (which the caller must
    not modify in place meanwhile).
    """
    tracks = _track(previous, current, max_corners, max_side, min_points, cache)
    if isinstance(tracks, CameraFit):
        return tracks
    a, b, tracked, px = tracks
    return _affine_fit(a, b, tracked, ransac_px * px, min_points)


def fit_homography_features(
    previous: np.ndarray,
    current: np.ndarray,
    max_corners: int = 300,
    max_side: int = 400,
    min_points: int = 12,
    ransac_px: float = 1.0,
    cache: dict | None = None,
) -> CameraFit:
    """Homography camera model between two grey frames from the corners of
    :func:`fit_affine_features` (same parameters), by RANSAC (``cv2.findHomography``).

    A homography that is implausible as a camera motion — it folds the frame (a corner behind
    the camera or the frame's orientation flipped) — or that has fewer than ``min_points``
    inliers is replaced by the affine fit of the same corners (``homography`` None).
    ``cache``: as in :func:`fit_affine_features`.
    """
    tracks = _track(previous, current, max_corners, max_side, min_points, cache)
    if isinstance(tracks, CameraFit):
        return tracks
    a, b, tracked, px = tracks
    h, w = current.shape
    hom, inl = cv2.findHomography(b, a, cv2.RANSAC, ransac_px * px)
    n_in = 0 if inl is None else int(inl.sum())
    if hom is None or n_in < min_points or not _plausible(hom, w, h):
        return _affine_fit(a, b, tracked, ransac_px * px, min_points)
    hom = hom / hom[2, 2]
    keep = inl.ravel() == 1
    q = np.c_[b[keep], np.ones(n_in)] @ hom.T
    residual = float(np.median(np.hypot(*(q[:, :2] / q[:, 2:] - a[keep]).T)))
    return CameraFit(None, tracked, n_in, hom, residual)


def fit_shift_features(
    previous: np.ndarray,
    current: np.ndarray,
    max_corners: int = 100,
    max_side: int = 200,
    min_points: int = 12,
    cache: dict | None = None,
) -> tuple[float, float] | None:
    """The camera's motion between two grey frames as one translation ``(dx, dy)``
    (full-resolution px: the scene point at ``x`` in ``previous`` is at ``x + (dx, dy)`` in
    ``current``): the median displacement of the corners of :func:`fit_affine_features`
    tracked at ``max_side`` px (the median ignores a moving flame's corners as RANSAC does,
    and with three fewer parameters it is steadier than the affine fit on few corners). None
    when fewer than ``min_points`` corners were tracked. ``cache``: as for
    :func:`fit_affine_features`."""
    tracks = _track(previous, current, max_corners, max_side, min_points, cache)
    if isinstance(tracks, CameraFit):
        return None
    a, b, _tracked, _px = tracks
    d = np.median(b - a, axis=0)
    return float(d[0]), float(d[1])


SHIFT_SIDE, SHIFT_CORNERS = 160, 100
""":class:`FrameShift` tracks the frames at this long side (px) with at most this many corners:
about a pixel is enough to carry a region grown by 12 px or a track's box, and it costs about
1.4 ms per frame."""

SHIFT_MIN_PX = 1.0
"""A shift under this (full-resolution px) counts as none (:class:`FrameShift`): on a still
camera the estimate's noise would otherwise walk whatever follows it away."""


class FrameShift:
    """The camera's translation from the previous frame of a stream to the current one
    (:func:`fit_shift_features`), estimated at most once a frame and only when asked.

    Call :meth:`advance` with every frame, in order; :meth:`get` then gives ``(dx, dy)`` in
    full-resolution px (the scene point at ``x`` in the previous frame is at ``x + (dx, dy)``
    now), or None when there is no previous frame of the same size, too few corners were
    tracked (a textureless view), or the motion is under ``min_px`` (a still camera's noise
    would otherwise walk whatever follows it away). One instance can serve several users of a
    frame (the learned hold and the tracker): the fit runs once. Frames are RGB (a
    :class:`~firesight.types.Frame`'s image), RGBA or grey; a grey frame that is not uint8 is
    scaled by its own range first."""

    def __init__(self, max_corners: int = SHIFT_CORNERS, max_side: int = SHIFT_SIDE,
                 min_px: float = SHIFT_MIN_PX):
        self.max_corners = max_corners
        self.max_side = max_side
        self.min_px = min_px
        self._grey: np.ndarray | None = None
        self._last: np.ndarray | None = None
        self._shift: tuple[float, float] | None = None
        self._done = False
        self._cache: dict = {}  # the working-size copy of a frame, reused by the next fit

    def advance(self, image: np.ndarray) -> None:
        """The stream's next frame (its grey copy is kept; no fit yet)."""
        self._last, self._grey = self._grey, _grey(image)
        self._done = False

    @property
    def shape(self) -> tuple[int, ...] | None:
        """The current frame's (height, width), or None before the first frame."""
        return None if self._grey is None else self._grey.shape

    def get(self) -> tuple[float, float] | None:
        """The shift from the previous frame to the current one (see the class), fitted on the
        first call after :meth:`advance`."""
        if not self._done:
            self._done = True
            self._shift = None
            last, grey = self._last, self._grey
            if last is not None and grey is not None and last.shape == grey.shape:
                d = fit_shift_features(last, grey, self.max_corners, self.max_side,
                                       cache=self._cache)
                if d is not None and np.hypot(*d) >= self.min_px:
                    self._shift = d
        return self._shift

    def reset(self) -> None:
        """Forget the stream (the next frame has no previous one)."""
        self._grey = self._last = self._shift = None
        self._done = False
        self._cache.clear()


def _grey(image: np.ndarray) -> np.ndarray:
    if image.ndim == 3:
        code = cv2.COLOR_RGBA2GRAY if image.shape[2] == 4 else cv2.COLOR_RGB2GRAY
        return cv2.cvtColor(image if image.dtype == np.uint8 else _as_u8(image), code)
    if image.dtype == np.uint8:
        return image
    lo, hi = float(image.min()), float(image.max())
    return np.zeros(image.shape, np.uint8) if hi <= lo else _as_u8((image - lo) / (hi - lo))


def _track(previous, current, max_corners, max_side, min_points, cache=None):
    """Corners of ``previous`` tracked into ``current``: ``(previous positions, current
    positions, number tracked, full-resolution px per working px)``, or a model-less
    :class:`CameraFit` when too few corners were found or tracked. ``cache``: see
    :func:`fit_affine_features`."""
    if previous.shape != current.shape or previous.ndim != 2:
        raise InputError("current", f"expected two grey frames of one size, got "
                         f"{previous.shape} and {current.shape}")
    h, w = current.shape
    scale = max(1.0, max(h, w) / float(max_side))
    size = (max(8, round(w / scale)), max(8, round(h / scale)))
    if cache is not None and cache.get("src") is previous and cache.get("size") == size:
        p0_img = cache["small"]
    else:
        p0_img = _as_u8(cv2.resize(previous, size, interpolation=cv2.INTER_AREA))
    p1_img = _as_u8(cv2.resize(current, size, interpolation=cv2.INTER_AREA))
    if cache is not None:
        cache.update(src=current, size=size, small=p1_img)
    sx, sy = w / size[0], h / size[1]
    corners = cv2.goodFeaturesToTrack(p0_img, max_corners, 0.01, 7, blockSize=7)
    if corners is None or len(corners) < min_points:
        return CameraFit(None, 0 if corners is None else len(corners), 0)
    p1, status, _err = cv2.calcOpticalFlowPyrLK(p0_img, p1_img, corners, None,
                                                winSize=(21, 21), maxLevel=3)
    ok = status.ravel() == 1
    tracked = int(ok.sum())
    if tracked < min_points:
        return CameraFit(None, tracked, 0)
    a = corners.reshape(-1, 2)[ok].astype(np.float64)
    b = p1.reshape(-1, 2)[ok].astype(np.float64)
    # Back to full-resolution pixel centres (level pixel i covers [i·s, (i+1)·s)).
    a = (a + 0.5) * (sx, sy) - 0.5
    b = (b + 0.5) * (sx, sy) - 0.5
    return a, b, tracked, max(sx, sy)


def _affine_fit(a: np.ndarray, b: np.ndarray, tracked: int, threshold: float,
                min_points: int) -> CameraFit:
    # Map current → previous position: previous ≈ M·[x; 1], so u(x) = x − M·[x; 1].
    m, inl = cv2.estimateAffine2D(b, a, method=cv2.RANSAC, ransacReprojThreshold=threshold)
    n_in = 0 if inl is None else int(inl.sum())
    if m is None or n_in < min_points:
        return CameraFit(None, tracked, n_in)
    keep = inl.ravel() == 1
    residual = float(np.median(np.hypot(*(np.c_[b[keep], np.ones(n_in)] @ m.T - a[keep]).T)))
    affine = np.hstack([np.eye(2) - m[:, :2], -m[:, 2:]])
    return CameraFit(affine, tracked, n_in, None, residual)


def _plausible(hom: np.ndarray, w: int, h: int) -> bool:
    """The homography keeps the frame's corners in front of the camera and its orientation."""
    c = np.array([[0, 0, 1], [w - 1, 0, 1], [w - 1, h - 1, 1], [0, h - 1, 1]], np.float64)
    q = c @ hom.T
    if not np.all(np.isfinite(q)) or np.any(q[:, 2] * hom[2, 2] <= 0):
        return False
    p = q[:, :2] / q[:, 2:]
    e = np.roll(p, -1, axis=0) - p
    cross = e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0]
    return bool(np.all(cross > 0))


def _as_u8(image: np.ndarray) -> np.ndarray:
    if image.dtype == np.uint8:
        return image
    return np.clip(image * 255.0 + 0.5, 0, 255).astype(np.uint8)
