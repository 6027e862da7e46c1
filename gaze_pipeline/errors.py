"""The errors the library raises for bad input, under one base.

Each names the file, line or frame at fault and says what to do; a caller that only needs to tell
bad input from a bug catches :class:`GazePipelineError` (the command line does). Each keeps the
standard exception it was before as a second base, so ``except ValueError`` and the like still
catch it.
"""

__all__ = [
    "DriveError",
    "ForestFileError",
    "GazePipelineError",
    "GlanceError",
    "ImageError",
    "ModelNotFoundError",
    "SourcePhotoError",
    "TableSetError",
    "VideoError",
]


class GazePipelineError(Exception):
    """Bad input: a message for the person who gave it, not a bug."""


class VideoError(GazePipelineError, RuntimeError):
    """A video that cannot be opened, or that stops decoding before its last frame."""


class ImageError(GazePipelineError, ValueError):
    """A still image that cannot be read, or whose data ends early (a truncated file)."""


class ModelNotFoundError(GazePipelineError, FileNotFoundError):
    """A model file (face-recognition-models's, or a face-mesh model) is missing or corrupt."""


class GlanceError(GazePipelineError, ValueError):
    """A glance annotation file that does not follow the format; the message names file and line."""


class DriveError(GazePipelineError, ValueError):
    """A drive folder that cannot be processed; the message names the folder and says what to fix."""


class TableSetError(GazePipelineError, ValueError):
    """Tables that do not belong together (different drives or versions), or none where some are
    needed; the message names the tables and what to rematerialize."""


class ForestFileError(GazePipelineError, ValueError):
    """A forest file that cannot be read: not this format, another version, truncated or damaged."""


class SourcePhotoError(GazePipelineError, ValueError):
    """A source photo with no detectable frontal face."""
