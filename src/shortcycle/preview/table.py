"""Gain table precomputed over CoM heights, cached on disk (paper Sec. 3.2)."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from shortcycle.exceptions import GainTableRangeError, InputError
from shortcycle.parameters import PreviewParameters
from shortcycle.preview.gains import PreviewGains, gains_from_riccati, riccati_solution

Array = NDArray[np.float64]

#: Environment variable that overrides the cache directory.
CACHE_ENV = "SHORTCYCLE_CACHE_DIR"
_FORMAT_VERSION = 1


def cache_dir() -> Path:
    """Directory of shortcycle's cache: ``$SHORTCYCLE_CACHE_DIR`` or the user cache dir."""
    override = os.environ.get(CACHE_ENV)
    if override:
        return Path(override)
    import platformdirs

    return Path(platformdirs.user_cache_dir("shortcycle"))


@dataclass(frozen=True)
class GainTable:
    """Preview gains Gx, Gp(1..N) for every CoM height of a regular grid.

    The table holds ``N = max(n_main, n_correction)`` preview gains; a shorter
    preview uses the first gains, since Gp(j) does not depend on N.

    Attributes:
        params: Parameters the table was built with.
        zh: Grid of CoM heights [m], shape (M,).
        Gx: Feedback gains, shape (M, 4).
        Gp: Preview gains, shape (M, N).
    """

    params: PreviewParameters
    zh: Array
    Gx: Array
    Gp: Array

    def __post_init__(self) -> None:
        for a in (self.zh, self.Gx, self.Gp):  # shared by every generator of a process
            a.setflags(write=False)

    def __setstate__(self, state: dict[str, object]) -> None:
        """Unpickled (sent to a worker process): read-only again, as made."""
        self.__dict__.update(state)
        self.__post_init__()

    def contains(self, zh: float) -> bool:
        """Whether ``zh`` [m] is within the table's grid (half a step beyond its ends)."""
        p = self.params
        half = 0.5 * p.zh_step
        return bool(np.isfinite(zh) and p.zh_min - half <= zh <= p.zh_max + half)

    def index(self, zh: float) -> int:
        """Index of the grid entry nearest to ``zh`` [m].

        Raises:
            GainTableRangeError: ``zh`` is outside the table (or not finite).
        """
        p = self.params
        if not self.contains(zh):
            raise GainTableRangeError(
                f"CoM height zh = {zh} m is outside the gain table [{p.zh_min}, {p.zh_max}] m"
            )
        i = round((zh - p.zh_min) / p.zh_step)
        return min(max(i, 0), self.zh.shape[0] - 1)

    def check_serves(self, params: PreviewParameters) -> None:
        """Refuse to serve ``params`` unless the table was built for their sampling period,
        gravity, weights and grid of CoM heights and holds their previews' gains (a table of
        other parameters would run the cart-table model and its gains at its own period).

        Raises:
            InputError: The first field that differs, named ``table.<field>``.
        """
        own = self.params
        for name in ("dt", "gravity", "r1", "r2", "zh_min", "zh_max", "zh_step"):
            theirs, ours = getattr(own, name), getattr(params, name)
            if theirs != ours:
                raise InputError(
                    f"table.{name}", f"the gain table was built with {theirs}, the parameters ask for {ours}"
                )
        needed = max(params.n_main, params.n_correction)
        if self.Gp.shape[1] < needed:
            raise InputError(
                "table.preview",
                f"the gain table holds {self.Gp.shape[1]} preview gains, the parameters need {needed}",
            )

    def lookup(self, zh: float, n_preview: int | None = None) -> PreviewGains:
        """Gains of the grid entry nearest to ``zh`` [m], with ``n_preview`` preview samples."""
        i = self.index(zh)
        n = self.Gp.shape[1] if n_preview is None else n_preview
        if not 0 < n <= self.Gp.shape[1]:
            raise InputError("n_preview", f"must be in 1..{self.Gp.shape[1]} samples, got {n}")
        p = self.params
        return PreviewGains(
            zh=float(self.zh[i]),
            dt=p.dt,
            r1=p.r1,
            r2=p.r2,
            gravity=p.gravity,
            Gx=self.Gx[i],
            Gp=self.Gp[i, :n],
        )


def table_key(params: PreviewParameters) -> str:
    """Hash of everything the table depends on; names the cache file."""
    fields = {
        "version": _FORMAT_VERSION,
        "dt": params.dt,
        "g": params.gravity,
        "r1": params.r1,
        "r2": params.r2,
        "n": max(params.n_main, params.n_correction),
        "zh": [params.zh_min, params.zh_max, params.zh_step],
    }
    return hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()[:16]


def build_gain_table(params: PreviewParameters, progress: bool = True) -> GainTable:
    """Solve the DARE for every CoM height of the grid (about one second)."""
    m = grid_size(params)
    zh = np.asarray(params.zh_min + params.zh_step * np.arange(m), dtype=np.float64)
    n = max(params.n_main, params.n_correction)
    Gx = np.empty((m, 4))
    Gp = np.empty((m, n))
    # disable None: drawn on a terminal only
    bar = tqdm(
        range(m), desc="preview gain table", unit="zh", disable=None if progress else True, file=sys.stderr
    )
    for i in bar:
        P = riccati_solution(float(zh[i]), params.dt, params.r1, params.r2, params.gravity)
        Gx[i], Gp[i] = gains_from_riccati(P, float(zh[i]), params.dt, params.r2, params.gravity, n)
    return GainTable(params=params, zh=zh, Gx=Gx, Gp=Gp)


#: What reading a damaged cache file may raise: not a zip file, truncated, a member
#: missing or malformed, unreadable.
_DAMAGED = (zipfile.BadZipFile, EOFError, KeyError, ValueError, OSError)


def grid_size(params: PreviewParameters) -> int:
    """Number M of CoM heights of the table grid."""
    return round((params.zh_max - params.zh_min) / params.zh_step) + 1


def read_cached_table(path: Path, params: PreviewParameters) -> GainTable | None:
    """The table cached in ``path``, or None if it is missing, unreadable or not the table
    of ``params`` (wrong shapes, a grid that differs, non-finite gains)."""
    try:
        with np.load(path) as data:
            table = GainTable(
                params=params,
                zh=np.asarray(data["zh"], dtype=np.float64),
                Gx=np.asarray(data["Gx"], dtype=np.float64),
                Gp=np.asarray(data["Gp"], dtype=np.float64),
            )
    except _DAMAGED:
        return None
    return table if _matches(table, params) else None


def _matches(table: GainTable, params: PreviewParameters) -> bool:
    """Whether ``table`` has the shapes and grid of ``params`` and finite gains."""
    m, n = grid_size(params), max(params.n_main, params.n_correction)
    if table.zh.shape != (m,) or table.Gx.shape != (m, 4) or table.Gp.shape != (m, n):
        return False
    grid = params.zh_min + params.zh_step * np.arange(m)
    return bool(
        np.allclose(table.zh, grid, rtol=0.0, atol=1e-9)
        and np.isfinite(table.Gx).all()
        and np.isfinite(table.Gp).all()
    )


def load_gain_table(
    params: PreviewParameters | None = None, directory: Path | None = None, progress: bool = True
) -> GainTable:
    """Load the gain table from the cache, building and caching it if missing or damaged.

    Args:
        params: Preview parameters (defaults: the paper's).
        directory: Cache directory (default: :func:`cache_dir`).
        progress: Show a progress bar on stderr while building.
    """
    params = params or PreviewParameters()
    directory = directory or cache_dir()
    path = directory / f"preview-gains-{table_key(params)}.npz"
    if path.exists():
        cached = read_cached_table(path, params)
        if cached is not None:
            return cached
        print(
            f"shortcycle: the cached gain table {path} is unreadable or damaged; rebuilding it",
            file=sys.stderr,
        )
    table = build_gain_table(params, progress=progress)
    _save(table, path)
    return table


def _save(table: GainTable, path: Path) -> None:
    """Write ``table`` to ``path`` atomically; a cache that cannot be written is reported and skipped."""
    tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(tmp, zh=table.zh, Gx=table.Gx, Gp=table.Gp)
        os.replace(tmp, path)
    except OSError as exc:  # read-only cache: work without it
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        print(f"shortcycle: could not cache the gain table in {path.parent}: {exc}", file=sys.stderr)
