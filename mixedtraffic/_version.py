"""The library version (read by the package, the CLI and the checkpoint cards)."""

__version__ = "0.1.0"
