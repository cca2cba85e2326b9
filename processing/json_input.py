"""Reading the station's JSON input files with one-line errors that name the file."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from processing.errors import InputError


def _reject_constant(name: str) -> float:
    raise ValueError(f"non-finite number {name}")


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"non-finite number {text}")
    return value


def read_json_file(path: Path) -> Any:
    """Parse a JSON file, rejecting NaN and Infinity; InputError if missing or malformed."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise InputError(path, "missing") from None
    except OSError as exc:
        raise InputError(path, f"cannot read: {exc.strerror or exc}") from None
    try:
        return json.loads(text, parse_constant=_reject_constant, parse_float=_finite_float)
    except ValueError as exc:
        raise InputError(path, f"malformed JSON: {exc}") from None
