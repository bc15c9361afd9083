"""The package's one exception type."""

from __future__ import annotations


class FunnelMjError(ValueError):
    """Raised for every invalid input: the message names the key, the value and what is allowed."""
