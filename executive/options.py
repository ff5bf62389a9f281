"""What the user typed, checked: the user-error type and ``key=value`` option parsing.

Shared by the CLI, the runner and the plugin host, so that none of them imports the CLI.
"""

from __future__ import annotations

import json
from typing import Any, Sequence

__all__ = ["EXIT_FAILURE", "EXIT_USAGE", "UserError", "parse_option_values"]

EXIT_USAGE = 2
EXIT_FAILURE = 1


class UserError(Exception):
    """An error caused by the user's input; printed as one line."""


def parse_option_values(pairs: Sequence[str] | None) -> dict[str, Any]:
    """``["noise=moderate", "seed=3"]`` -> ``{"noise": "moderate", "seed": 3}`` (JSON values where they parse)."""
    options: dict[str, Any] = {}
    for pair in pairs or ():
        key, sep, raw = pair.partition("=")
        if not sep or not key:
            raise UserError(f"option {pair!r} is not of the form key=value")
        try:
            options[key] = json.loads(raw)
        except json.JSONDecodeError:
            options[key] = raw
    return options
