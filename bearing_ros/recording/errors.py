"""The errors of the recording package (one tree; foreign errors are translated where they enter)."""


class RecordingError(Exception):
    """A recording that cannot be used; ``str()`` is one line for the user."""
