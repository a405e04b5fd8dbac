"""Reading the project's TOML files (scenarios, campaigns) with one clear error."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from shortcycle.exceptions import InputError


def read_toml(path: Path, error: type[InputError] = InputError) -> dict[str, Any]:
    """The table of the TOML file ``path``.

    Raises:
        error: naming the file, if it cannot be read or is not valid TOML.
    """
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise error(str(path), f"is not valid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(str(path), f"cannot be read: {exc}") from None
