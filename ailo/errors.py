"""The one exception type a user sees.

Every bad input (unknown task, mismatch or algorithm; a missing, corrupt or wrong-shaped HDF5
file; NaN in data; an incompatible checkpoint) raises :class:`AiloError` with a one-line message
that names the problem *and* the fix. The CLI turns it into that line on stderr and exit code 2.
"""


class AiloError(ValueError):
    """A user-facing error whose message is one line: the problem, then the fix."""
