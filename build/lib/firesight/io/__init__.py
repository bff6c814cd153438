"""I/O at the edges: frame sources, output sinks and drawing overlays."""

from .sinks import JsonlSink, MaskSink, VideoSink
from .sources import FolderSource, Source, StreamSource, VideoSource, open_source, read_image

__all__ = [
    "FolderSource",
    "JsonlSink",
    "MaskSink",
    "Source",
    "StreamSource",
    "VideoSink",
    "VideoSource",
    "open_source",
    "read_image",
]
