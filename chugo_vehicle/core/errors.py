"""The package's one exception type."""


class ChugoError(Exception):
    """Raise for any invalid input, configuration or file the package is given."""
