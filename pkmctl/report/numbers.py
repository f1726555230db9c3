"""How the report prints numbers: an estimate with its standard deviation at matching digits, and
no floating-point round-off shown as a value.

- `with_std(x, s)`: s rounded to two significant digits, x rounded to the same decimal place,
  "x ± s" (a common power of ten when the numbers are very small or large: "(x ± s)e-5").
- `clean(v, scale)`: 0 when |v| is below `ROUNDOFF` x `scale` (`scale` the magnitude of the
  quantities v was computed from, e.g. the largest nominal parameter of the same unit): the sum
  of CAD terms that cancel leaves 1e-17, not a value.
- `sig(v)`: a plain number to 4 significant digits (what the claims table prints).
- `cell_text(v)`: a table cell as the HTML page and the PDF print it (floats to 6 significant
  digits, integers whole, text as it is)."""
from __future__ import annotations

import math

ROUNDOFF = 1e-12  # far above double round-off (1e-16 relative), far below any physical difference
SCIENTIFIC_BELOW = 1e-3
SCIENTIFIC_FROM = 1e5


def clean(value: float, scale: float) -> float:
    """`value`, or 0.0 where it is round-off of quantities of magnitude `scale` (same unit)."""
    return 0.0 if abs(value) <= ROUNDOFF * abs(scale) else float(value)


def _fixed(value: float, decimals: int) -> str:
    text = f"{round(value, decimals):.{max(decimals, 0)}f}"
    return text[1:] if text.startswith("-") and float(text) == 0 else text


def with_std(value: float, std: float) -> str:
    """`value` ± `std`, the std to two significant digits and the value to the same decimal place."""
    if not (math.isfinite(value) and math.isfinite(std)) or std <= 0:
        return f"{sig(value)} ± {sig(std)}"
    exponent = 0
    magnitude = max(abs(value), std)
    if magnitude < SCIENTIFIC_BELOW or magnitude >= SCIENTIFIC_FROM:
        exponent = math.floor(math.log10(magnitude))
        value, std = value / 10.0 ** exponent, std / 10.0 ** exponent
    decimals = 1 - math.floor(math.log10(std))
    if round(std * 10.0 ** decimals) >= 100:  # 0.0996 rounds to 0.100: two digits are 0.10
        decimals -= 1
    std_text = _fixed(std, decimals)
    if decimals < 0:  # tens or more: round to the place, print as an integer
        value, std = round(value, decimals), round(std, decimals)
        text = f"{int(value)} ± {int(std)}"
    else:
        text = f"{_fixed(value, decimals)} ± {std_text}"
    return f"({text})e{exponent}" if exponent else text


def sig(value: float, digits: int = 4) -> str:
    """`value` to `digits` significant digits (0 prints 0)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return str(value)
    if isinstance(value, int):
        return str(value)
    if value == 0 or not math.isfinite(value):
        return f"{value:g}"
    rounded = float(f"{value:.{digits}g}")
    if 1e-4 <= abs(rounded) < 1e6:  # plain decimals: 1020, not 1.02e+03
        return f"{rounded:.10f}".rstrip("0").rstrip(".")
    return f"{rounded:.{digits}g}"


def cell_text(value) -> str:
    """A table cell's text: floats to 6 significant digits, integers whole, anything else as str."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return str(value)
    return f"{value:d}" if isinstance(value, int) else f"{value:.6g}"
