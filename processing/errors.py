"""Named errors of the processing package. The CLI turns them into one line and exit 2."""


class ProcessingError(Exception):
    """Base of every error the processing stages raise on bad input."""


class CloudFormatError(ProcessingError):
    """A point-cloud file that cannot be read: missing, empty, truncated, garbage."""


class NoMapError(ProcessingError):
    """The survey's data were read, but cannot give a map (the video does not
    resolve the plants, too few frames register, no rows): fly again."""


class LocateError(ProcessingError):
    """The cloud holds no usable field (too few points, no rows, bad options)."""


class EvaluationError(ProcessingError):
    """Plant or truth tables that cannot be compared."""


class VideoError(ProcessingError):
    """A video that cannot be used: missing, not a video, truncated, unreadable."""


class FlightLogError(ProcessingError):
    """A flight log that cannot be used: missing columns, no samples, gaps, no video."""
