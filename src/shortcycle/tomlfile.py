"""Reading the project's TOML files (scenarios, campaigns) with one clear error."""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path
from typing import Any

from shortcycle.exceptions import InputError


def read_toml(
    path: Path, error: type[InputError] = InputError, what: str = "", keys: str = ""
) -> dict[str, Any]:
    """The table of the TOML file ``path`` (UTF-8, a byte-order mark allowed); ``keys`` is
    the prefix of its keys in errors (``"robot"``: ``robot.pelvis_height``).

    Raises:
        error: naming the file (after ``what``, e.g. "scenario"), if it is a folder, cannot
            be read or is not valid TOML; or naming the key, for an integer too large for a
            float (TOML integers have any number of digits; every number here is a float).
    """
    field = f"{what} {path}" if what else str(path)
    if path.is_dir():
        raise error(field, "is a folder, not a TOML file")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8-sig"))
    except tomllib.TOMLDecodeError as exc:
        raise error(field, f"is not valid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(field, f"cannot be read: {exc}") from None
    except ValueError:  # not a TOMLDecodeError: an integer of more digits than Python converts
        raise error(field, f"holds an integer of more than {sys.get_int_max_str_digits()} digits") from None
    _check_integers(data, keys, error)
    return data


#: The largest integer a float holds (every larger one overflows ``float()``).
_LARGEST = int(sys.float_info.max)


def digits(value: int) -> int:
    """About how many decimal digits ``value`` has (``str`` refuses beyond 4300 of them)."""
    return int(abs(value).bit_length() * 0.30103) + 1


def _check_integers(value: object, key: str, error: type[InputError]) -> None:
    """Refuse an integer of ``value`` (a TOML table, array or value at ``key``) beyond a float."""
    if isinstance(value, dict):
        for name, item in value.items():
            _check_integers(item, f"{key}.{name}" if key else str(name), error)
    elif isinstance(value, list):
        for j, item in enumerate(value):
            _check_integers(item, f"{key}[{j}]", error)
    elif isinstance(value, int) and not isinstance(value, bool) and abs(value) > _LARGEST:
        raise error(key, f"is a number too large (about {digits(value)} digits)")
