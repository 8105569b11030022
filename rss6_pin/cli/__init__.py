"""The ``rss6`` command line."""

from .app import main

__all__ = ["main"]
