"""How td3lab writes a number for people: the status line, the sweep's table, the cli's summary, the report."""

from __future__ import annotations

import math


def num(x: float | None, digits: int = 1) -> str:
    """``x`` to ``digits`` decimals; "-" where there is no value (None or NaN)."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return f"{x:.{digits}f}"
