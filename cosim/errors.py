"""The one exception type for errors a user can cause; the CLI prints it and exits 2."""


class CosimError(Exception):
    """Bad input or a failed external component; the message names the field/file and what was expected."""
