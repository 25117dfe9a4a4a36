"""The exception tree: every error quadfront raises on purpose is a QuadfrontError."""


class QuadfrontError(Exception):
    """Base of all quadfront errors; the CLI prints its message as one line."""


class DomainError(QuadfrontError):
    """The input domain is invalid or unreadable (the message names the ring and a point)."""


class SizeError(QuadfrontError):
    """The requested element size is invalid or would produce too many elements."""


class MeshingError(QuadfrontError):
    """The engine could not produce a valid mesh (should not happen; a bug if it does)."""


class OptionError(QuadfrontError):
    """A bad option value (unknown policy, unknown output extension, ...)."""


class WeightsError(QuadfrontError):
    """A weights file is missing, unreadable or of another schema."""
