"""The sweep's one error type."""


class SweepError(ValueError):
    """Bad sweep input (a grid, a folder, cluster options): the CLI's one-line error, exit status 2."""
