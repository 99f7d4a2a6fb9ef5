"""Error types of the library: a message that names the problem, for users and the CLI."""


class MwError(Exception):
    """Base class of every error the library raises on bad input; the CLI prints its message."""


class AudioError(MwError):
    """Audio that is missing, unreadable, silent, too short or not finite."""


class TempoError(MwError):
    """A tempo outside what the robot can step, or no tempo to be found."""


class ObservationError(MwError):
    """An observation or action with the wrong shape or non-finite values."""


class CheckpointError(MwError):
    """A checkpoint that is missing or does not match the configuration it is loaded with."""
