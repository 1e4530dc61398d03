"""Command-line options as request fields: only the ones the user gave."""

from __future__ import annotations

import argparse
from typing import Any


def given(args: argparse.Namespace, **fields: str) -> dict[str, Any]:
    """`{field: args.<option>}` for each `field="option"` whose value is not None (an option
    left out is left to the service's default, not sent as null)."""
    return {key: getattr(args, option) for key, option in fields.items()
            if getattr(args, option) is not None}
