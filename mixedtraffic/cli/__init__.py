"""The command line, one parser for every subcommand (``mixedtraffic --help``).

- :mod:`~mixedtraffic.cli.main`: the parser, ``demo``, ``replay`` and ``evaluate``;
- :mod:`~mixedtraffic.cli.learning`: ``train``;
- :mod:`~mixedtraffic.cli.experiments`: ``sweep`` and ``report``.

Heavy libraries (torch, SB3) are imported by the commands, not by the parser.
"""

from __future__ import annotations

from mixedtraffic.cli.main import build_parser, main

__all__ = ["build_parser", "main"]
