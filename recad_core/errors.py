"""Exceptions with messages meant for users: each says what was wrong and where."""


class RecadError(Exception):
    """Base class of every error RECAD raises on purpose."""


class ValidationError(RecadError, ValueError):
    """A box, sketch or model breaks the representation's rules."""


class FieldError(ValidationError):
    """A value read from a file is missing or has the wrong type; the message names the field."""


class RecadFileError(RecadError):
    """A `*.recad.json` (or other input) file cannot be read as what it claims to be."""


class ImportSkip(RecadError):
    """A source model that cannot be represented; the message is the skip reason."""

    def __init__(self, reason: str, detail: str = "") -> None:
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason
        self.detail = detail
