"""Reading the project's TOML files (scenarios, campaigns) with one clear error."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from shortcycle.exceptions import InputError


def read_toml(path: Path, error: type[InputError] = InputError, what: str = "") -> dict[str, Any]:
    """The table of the TOML file ``path`` (UTF-8, a byte-order mark allowed).

    Raises:
        error: naming the file (after ``what``, e.g. "scenario"), if it is a folder, cannot
            be read or is not valid TOML.
    """
    field = f"{what} {path}" if what else str(path)
    if path.is_dir():
        raise error(field, "is a folder, not a TOML file")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8-sig"))
    except tomllib.TOMLDecodeError as exc:
        raise error(field, f"is not valid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(field, f"cannot be read: {exc}") from None
