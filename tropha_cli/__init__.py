"""tropha: vision-guided wireless charging between robots (robot energy trophallaxis)."""

__version__ = "0.1.0"
