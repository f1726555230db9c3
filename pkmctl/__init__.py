"""pkmctl: identification and learning control of a hexapod (library and CLI)."""

__version__ = "0.1.0"
