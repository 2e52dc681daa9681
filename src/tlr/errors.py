"""The one exception type the CLI turns into a one-line message and a non-zero exit."""


class TlrError(Exception):
    """A user-facing error: bad input, a missing file, an invalid option.

    The message says what was expected and what was found; the CLI prints it on one line.
    """
