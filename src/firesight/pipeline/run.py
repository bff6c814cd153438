"""The detection loop: a source through a detector into sinks, with progress and clean stops."""

from __future__ import annotations

import logging
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

from ..io.sinks import Sink
from ..io.sources import Source
from ..types import FrameResult
from .detector import Detector

__all__ = ["RunSummary", "run_detection"]

log = logging.getLogger(__name__)


@dataclass
class RunSummary:
    """What a run did: frame counts, alarms, speed, and whether it was interrupted."""

    source: str
    method: str
    frames: int = 0
    bad_frames: int = 0
    alarm_frames: int = 0
    first_alarm_frame: int | None = None
    tracks: set[int] = field(default_factory=set)
    seconds: float = 0.0
    interrupted: bool = False
    sequences: int = 1
    stills: bool = False
    stage_seconds: dict[str, float] = field(default_factory=dict)

    @property
    def fps(self) -> float:
        """Frames per second over the whole run (detector + sinks)."""
        return self.frames / self.seconds if self.seconds > 0 else 0.0

    def line(self) -> str:
        """One human-readable summary line."""
        alarm = (f"first alarm at frame {self.first_alarm_frame}" if self.first_alarm_frame
                 is not None else "no alarm")
        s = (f"{self.source}: {self.frames} frames with {self.method} in {self.seconds:.1f} s "
             f"({self.fps:.1f} frames/s), {len(self.tracks)} tracks, {alarm}")
        if self.bad_frames:
            s += f", {self.bad_frames} bad frames skipped"
        if self.stills:
            s += " (stills: detector reset before each)"
        elif self.sequences > 1:
            s += f", {self.sequences} sequences (frame size changed; detector reset at each)"
        if self.interrupted:
            s += " (interrupted)"
        return s


def run_detection(
    source: Source,
    detector: Detector,
    sinks: Sequence[Sink] = (),
    progress: bool = True,
    max_frames: int | None = None,
    stills: bool = False,
) -> RunSummary:
    """Run ``detector`` over ``source``, writing each result to every sink.

    When the frame size changes (a folder of stills, several cameras in one folder) the detector
    is reset: the new size starts a new sequence (track ids keep counting up). With ``stills``
    every frame is a sequence of its own (the detector reset before each: no tracking, no
    alarm persistence, no hold in time — each image judged alone, as the harness scores
    stills).
    Ctrl-C stops after the current frame; every sink is closed (flushed) whatever happens, and
    the summary says the run was interrupted. Exceptions other than KeyboardInterrupt propagate
    after the sinks are closed, so outputs up to the failing frame are kept.
    """
    summary = RunSummary(source.name, detector.name, stills=stills)
    total = source.length
    if max_frames is not None and total is not None:
        total = min(total, max_frames)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, unit="frame", desc=source.name[:30], file=sys.stderr,
                   dynamic_ncols=True, leave=False)
    t0 = time.perf_counter()
    shape: tuple[int, int] | None = None
    try:
        for frame in source:
            if max_frames is not None and summary.frames >= max_frames:
                break
            if stills and summary.frames:
                detector.reset()
                summary.sequences += 1
            elif shape is not None and frame.shape != shape:
                # A folder of stills or of several cameras: a new image size is a new sequence.
                detector.reset()
                summary.sequences += 1
                log.info("%s: frame size changes at %s (%dx%d): a new sequence starts",
                         source.name, frame.name, frame.shape[1], frame.shape[0])
            shape = frame.shape
            result: FrameResult = detector.process(frame)
            for sink in sinks:
                sink.write(result)
            summary.frames += 1
            for k, v in result.timings.items():
                summary.stage_seconds[k] = summary.stage_seconds.get(k, 0.0) + v
            summary.tracks.update(d.track_id for d in result.detections)
            if result.alarm:
                summary.alarm_frames += 1
                if summary.first_alarm_frame is None:
                    summary.first_alarm_frame = frame.index
            if bar is not None:
                bar.update(1)
                if summary.frames % 10 == 0:
                    el = time.perf_counter() - t0
                    bar.set_postfix(fps=f"{summary.frames / el:.1f}", refresh=False)
    except KeyboardInterrupt:
        summary.interrupted = True
        log.warning("interrupted by the user after %d frames", summary.frames)
    finally:
        summary.seconds = time.perf_counter() - t0
        summary.bad_frames = source.bad_frames
        if bar is not None:
            bar.close()
        for sink in sinks:
            sink.close()
        source.close()
    return summary
