"""mixedtraffic: multi-agent RL for cooperative autonomous driving in mixed-autonomy traffic."""

__version__ = "0.1.0"
