"""Error types of the ``v2x`` package.

``V2XError`` is the one type for problems a user can cause (bad configuration, a malformed
message handed to a decoder, a bus that cannot be reached); the message names the field or
the endpoint and what was expected. Subclasses narrow it down for callers that want to
tell them apart.
"""


class V2XError(ValueError):
    """A V2X component got something it cannot use; the message says which field and what was expected."""


class MessageDecodeError(V2XError):
    """Bytes that do not decode into a valid message (malformed MessagePack, wrong type, value out of range).

    Parameters
    ----------
    message
        Human-readable description naming the message type and field.
    reason
        Short machine-readable tag: ``"malformed"`` (not MessagePack / wrong shape) or
        ``"out_of_range"`` (well-formed but a field violates its declared range or a cross-field rule).
    """

    def __init__(self, message: str, reason: str = "malformed") -> None:
        super().__init__(message)
        self.reason = reason


class BusTimeoutError(V2XError):
    """The lockstep barrier or the start-up handshake did not complete in time (peer gone or frozen)."""
