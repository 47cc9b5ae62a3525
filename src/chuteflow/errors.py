"""The errors chuteflow raises for bad input. The CLI turns each into one line and exit status 2."""


class ChuteflowError(Exception):
    """Base class: a problem the user can fix, stated in one line."""


class ConfigError(ChuteflowError, ValueError):
    """A configuration key, value or file is not acceptable."""


class OutputError(ChuteflowError, OSError):
    """An output path cannot be written."""


class StateError(ChuteflowError, ValueError):
    """A field (initial surface, checkpoint) is not a valid state."""
