"""Reading a JSON object from a file the user names, with one-line errors."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from planner.exceptions import InvalidInputError


def read_json_object(path: Path, what: str) -> dict[str, Any]:
    """The JSON object in `path`; `what` names the file in the errors ("task file").

    Raises:
        InvalidInputError: missing, unreadable, not JSON, or not a JSON object.
    """
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise InvalidInputError(f"{what} not found: {path}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InvalidInputError(f"{what} {path} is not valid JSON: {exc}") from None
    except OSError as exc:
        raise InvalidInputError(f"{what} {path}: {exc.strerror or exc}") from None
    if not isinstance(data, dict):
        raise InvalidInputError(f"{what} {path} must hold a JSON object")
    return data
