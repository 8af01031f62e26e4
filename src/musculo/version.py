"""The version of musculo."""

__version__ = "0.4.0"
