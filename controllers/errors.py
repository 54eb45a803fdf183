"""The error type controllers raise for problems a user can cause (bad parameters, missing weights)."""


class ControllerError(ValueError):
    """A controller was configured with something it cannot use; the message says what and why."""
