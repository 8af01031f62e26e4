"""The version of musculo."""

__version__ = "0.1.0"
