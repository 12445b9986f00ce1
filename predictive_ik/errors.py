"""Exception hierarchy: every error the package raises derives from PredictiveIKError."""


class PredictiveIKError(Exception):
    """Base class of all predictive_ik errors."""


class ConfigError(PredictiveIKError, ValueError):
    """A configuration field has a bad value; the message names the field and the value."""


class InputError(PredictiveIKError, ValueError):
    """Bad run-time input (a path, a joint state); the message names the field and the value."""


class UnreachableError(PredictiveIKError):
    """A Cartesian point cannot be reached within the joint limits."""


class SolverError(PredictiveIKError):
    """A QP solver failed in a way that cannot be handled by braking."""


class BadInput(InputError):
    """A rejected input; ``field`` names the message field, ``value`` its offending value."""

    def __init__(self, field: str, value, reason: str):
        """Record the field [name], its value and the reason of the rejection."""
        self.field, self.value, self.reason = field, value, reason
        super().__init__(f'{field} = {value!r}: {reason}')
