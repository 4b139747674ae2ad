"""The exception tree of ltlmdp.

Every error the package raises for bad input derives from :class:`LtlmdpError`
and also from the builtin that fits (``ValueError`` for malformed input,
``FileNotFoundError`` for a missing file, ...), so callers may catch either.

An error may carry the *source* (a file name or ``"<formula>"``), a 1-based
*line* and *column*; ``str(err)`` is then ``SOURCE:LINE: message``, the one-line
form the CLI prints.
"""

from __future__ import annotations

__all__ = [
    "LtlmdpError",
    "ModelError",
    "FormatError",
    "PrismError",
    "JaniError",
    "LtlSyntaxError",
    "AutomatonError",
    "HoaError",
    "LimitError",
    "StateLimitError",
    "LabelError",
    "PolicyError",
    "PropertyError",
    "SolverError",
    "ParameterError",
    "InputFileNotFound",
    "OutputError",
    "InconsistencyError",
]


class LtlmdpError(Exception):
    """Base class of every error raised by ltlmdp for bad input or failed solves."""

    def __init__(
        self,
        message: str,
        *,
        source: str | None = None,
        line: int | None = None,
        column: int | None = None,
        detail: str | None = None,
    ) -> None:
        super().__init__(message)
        self.message = message
        self.source = source
        self.line = line
        self.column = column
        #: optional extra lines (e.g. a formula with a caret) shown after the message
        self.detail = detail

    def located(self, source: str | None = None, line: int | None = None) -> "LtlmdpError":
        """Fill in the source and line if they are not known yet; returns self."""
        if self.source is None:
            self.source = source
        if self.line is None:
            self.line = line
        return self

    def __str__(self) -> str:
        where = ""
        if self.source is not None:
            where = self.source + ":"
            if self.line is not None:
                where += f"{self.line}:"
                if self.column is not None:
                    where += f"{self.column}:"
            where += " "
        return where + self.message


class ModelError(LtlmdpError, ValueError):
    """An MDP that violates the model's invariants (probabilities, successors, ...).

    ``state`` and ``choice`` name the offending state and choice row where known,
    so that a reader can point at the line of its file that defined them.
    """

    def __init__(self, message: str, *, state: int | None = None,
                 choice: int | None = None, **kwargs) -> None:
        super().__init__(message, **kwargs)
        self.state = state
        self.choice = choice


class FormatError(ModelError):
    """A model file that does not follow its format."""


class PrismError(FormatError):
    """A PRISM-language model or expression that is malformed, ill-typed or breaks its semantics.

    ``str(err)`` names the file, line and column of the construct; ``detail`` shows
    the line with a caret and, for errors found while building, the state.
    """


class JaniError(FormatError):
    """A JANI model that is malformed, ill-typed, unsupported or breaks its semantics.

    ``str(err)`` names the file and the JSON path of the construct
    (``model.jani: automata[0].edges[3].destinations[1]: ...``).
    """


class InputFileNotFound(LtlmdpError, FileNotFoundError):
    """An input file that does not exist."""


class LtlSyntaxError(LtlmdpError, ValueError):
    """A malformed LTL formula."""


class AutomatonError(LtlmdpError, ValueError):
    """An automaton that is not usable (not deterministic, unsupported acceptance, ...)."""


class HoaError(AutomatonError):
    """A malformed or unsupported HOA file."""


class LimitError(LtlmdpError, ValueError):
    """An input, or something built from it, larger than a configured limit.

    Bad input like any other :class:`LtlmdpError` (exit code 2 in the CLI): the
    limit (``--state-limit`` in the CLI, a ``limit`` argument in Python) is the user's to raise.
    """


class StateLimitError(LimitError):
    """A construction that would exceed its configured state limit: an automaton (the
    LTL translator), a product, or the reachable states of a PRISM model."""


class LabelError(LtlmdpError, ValueError):
    """A formula or policy that names a label or action the model does not have."""


class PolicyError(LtlmdpError, ValueError):
    """A policy or controller that does not fit the model."""


class PropertyError(LtlmdpError, ValueError):
    """A property of a property file that cannot be checked: not supported
    (``not_supported``), or an error met while checking it. The other properties
    of the file still are (each result records its error)."""

    def __init__(self, message: str, *, not_supported: bool = False, **kwargs) -> None:
        super().__init__(message, **kwargs)
        self.not_supported = not_supported


class SolverError(LtlmdpError, RuntimeError):
    """A numerical solver that did not return a usable answer."""


class OutputError(LtlmdpError, OSError):
    """An output location that cannot be written (missing folder, a directory, no permission, ...)."""


class InconsistencyError(LtlmdpError, RuntimeError):
    """Two parts of the program that check each other disagree (an internal error, not bad input).

    Raised where one computation can check another: a certified probability
    above Pmax beyond the tolerance, bounds that cross, a certificate that
    does not re-check, the LP and policy iteration disagreeing. The CLI exits
    with code 3.
    """


class ParameterError(LtlmdpError, ValueError):
    """A parameter out of its range or not among its choices (a discount of 1.5, an unknown method, ...)."""
