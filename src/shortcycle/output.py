"""The output folder of a command, checked before any computation.

:func:`prepare_output` creates the folder, proves that a file can be written
in it (a temporary probe file), refuses names the run would have to write but
cannot (a folder in the way), and removes the outputs of an earlier run that this
run will not write, so that the folder never mixes two runs: those the folder's
:data:`MANIFEST` lists (a file of the user's that happens to share a name, a ``table.md``
or a ``walk.mp4`` say, is left alone). A campaign's runs are never removed by another
command, which refuses their folder.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import tempfile
from collections.abc import Collection, Iterator, Sequence
from pathlib import Path
from typing import Any

from shortcycle.exceptions import OutputError

#: The file in an output folder that lists what the last run there wrote, one name a line.
MANIFEST = ".shortcycle-outputs"
#: What a campaign has run (``campaign``, ``experiment push-sweep``): hours of runs, which a
#: command that does not write them refuses to remove.
CAMPAIGN_DATA = ("runs.csv", "campaign.json")


def counted(n: int, noun: str) -> str:
    """``n`` and ``noun``, plural unless one (``1 adjustment``, ``3 deadline misses``)."""
    if n == 1:
        return f"1 {noun}"
    return f"{n} {noun}es" if noun.endswith(("s", "sh", "ch", "x")) else f"{n} {noun}s"


def out_folder(given: str | None, default: str | Path, field: str = "--out") -> Path:
    """The folder of ``--out``: ``given``, or ``default`` when the flag was not given.

    Raises:
        OutputError: ``given`` is empty or blank (it would be the working folder, or the
            default, unasked).
    """
    if given is None:
        return Path(default)
    if not given.strip():
        raise OutputError(field, "is empty; give a folder")
    return Path(given)


def prepare_output(folder: Path, writes: Collection[str], field: str = "--out") -> Path:
    """Make ``folder`` ready for a run.

    Args:
        folder: The output folder; created with its parents if missing.
        writes: Names of the files this run will write in it. The files the folder's
            :data:`MANIFEST` lists (what the last run there wrote) that this run will not
            write are removed, as stale outputs of that run, but for :data:`CAMPAIGN_DATA`,
            whose presence refuses the folder; a folder without a manifest keeps its files
            (one of the user's that only shares a name with an output stays). The manifest
            then lists ``writes``.
        field: The option that named the folder, for the error.

    Returns:
        ``folder``.

    Raises:
        OutputError: naming ``field``, if the folder cannot be created or written in,
            a file to write is a folder, a stale output cannot be removed, or the folder holds
            a campaign's runs that this run would not write.
    """
    try:
        held = [name for name in CAMPAIGN_DATA if name not in writes and (folder / name).is_file()]
    except OSError as exc:  # a name too long for the file system, a folder one may not enter
        raise OutputError(field, f"cannot use {folder}: {_reason(exc)}") from None
    if held:
        raise OutputError(field, f"{folder} holds a campaign's runs ({held[0]}); give another folder")
    _create(folder, field)
    _probe(folder, field)
    for name in writes:
        if (folder / name).is_dir():
            raise OutputError(field, f"{folder / name} is a folder; the run would write a file there")
    earlier = _manifest(folder)
    stale = [name for name in earlier if name not in writes]
    remove_stale(folder, stale, field)
    try:
        (folder / MANIFEST).write_text("".join(f"{name}\n" for name in writes))
    except OSError as exc:
        raise OutputError(field, f"cannot write {folder / MANIFEST}: {_reason(exc)}") from None
    return folder


@contextlib.contextmanager
def finished(path: Path) -> Iterator[Path]:
    """A file written whole or not at all: the block writes the path yielded (a hidden one
    beside ``path``, with its suffix), which replaces ``path`` when the block ends; an error
    or a Ctrl-C within it leaves no part of the file (and ``path`` as it was)."""
    part = path.with_name(f".{path.stem}.part{path.suffix}")
    try:
        yield part
        os.replace(part, path)
    finally:
        with contextlib.suppress(OSError):
            part.unlink(missing_ok=True)


def write_summary(summary: dict[str, Any], out: Path) -> None:
    """``summary.json`` in ``out``, whole or not at all (:func:`finished`)."""
    with finished(out / "summary.json") as part:
        part.write_text(json.dumps(summary, indent=2) + "\n")


@contextlib.contextmanager
def streamed_run(folder: Path, writes: Collection[str], what: str = "run") -> Iterator[None]:
    """A run that streams its files ``writes`` into ``folder``: an earlier run's are removed
    first (not to be taken for this one's if it stops); if it is interrupted (Ctrl-C), the
    manifest lists what it wrote and stderr says what holds it (``what``: "run", "drive")."""
    remove_stale(folder, writes)
    try:
        yield
    except KeyboardInterrupt:
        with contextlib.suppress(OSError):
            (folder / MANIFEST).write_text("".join(f"{n}\n" for n in writes if (folder / n).is_file()))
        if (folder / "sim.csv").exists():  # written by the loop as it stopped
            partial = f"{folder}/pattern.csv and sim.csv hold the {what} up to the interruption"
            print(f"shortcycle: {partial}", file=sys.stderr)
        raise


def _manifest(folder: Path) -> list[str]:
    """The names the folder's manifest lists (none without one); only plain file names."""
    try:
        text = (folder / MANIFEST).read_text()
    except (OSError, UnicodeDecodeError):
        return []
    names = [line.strip() for line in text.splitlines()]
    unsafe = {"", ".", "..", MANIFEST, *CAMPAIGN_DATA}
    return [n for n in names if n not in unsafe and "/" not in n]


def remove_stale(folder: Path, names: Collection[str], field: str = "--out") -> None:
    """Remove the files ``names`` from ``folder`` where they exist.

    Raises:
        OutputError: naming ``field``, if one exists and cannot be removed.
    """
    for name in names:
        path = folder / name
        if path.is_dir():
            raise OutputError(field, f"{path} is a folder where an earlier run's output was expected")
        try:
            path.unlink(missing_ok=True)
        except OSError as exc:
            raise OutputError(field, f"cannot remove the stale {path}: {_reason(exc)}") from None


def _create(folder: Path, field: str) -> None:
    """Create ``folder`` and its parents; OutputError naming ``field`` if impossible."""
    blocker = _file_in_the_way(folder)
    if blocker is not None:
        why = (
            f"{folder} is a file"
            if blocker == folder
            else f"{folder} cannot be a folder: {blocker} is a file"
        )
        raise OutputError(field, why)
    dangling = next((p for p in (folder, *folder.parents) if p.is_symlink() and not p.exists()), None)
    if dangling is not None:
        raise OutputError(field, f"{dangling} is a symbolic link to nothing ({dangling.readlink()})")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(field, f"cannot create the folder {folder}: {_reason(exc)}") from None


def _file_in_the_way(folder: Path) -> Path | None:
    """``folder`` or the nearest of its parents that exists and is not a folder, if any."""
    for path in (folder, *folder.parents):
        if path.exists():
            return None if path.is_dir() else path
    return None


def _probe(folder: Path, field: str) -> None:
    """Write and remove a small file in ``folder``; OutputError naming ``field`` if impossible."""
    try:
        handle, name = tempfile.mkstemp(prefix=".shortcycle-probe-", dir=folder)
    except OSError as exc:
        raise OutputError(field, f"cannot write in {folder}: {_reason(exc)}") from None
    try:
        os.write(handle, b"probe")
    except OSError as exc:
        raise OutputError(field, f"cannot write in {folder}: {_reason(exc)}") from None
    finally:
        os.close(handle)
        with contextlib.suppress(OSError):
            os.unlink(name)


def _reason(exc: OSError) -> str:
    """The system's words for ``exc`` (e.g. "Read-only file system")."""
    return exc.strerror or str(exc)


def print_wrote(out: Path, names: Sequence[str]) -> None:
    """One line naming the files written in ``out``."""
    print(f"wrote {out / names[0]}" + "".join(f", {name}" for name in names[1:]))


def video_written(summary: dict[str, Any], name: str, out: Path, wanted: bool) -> bool:
    """Whether the run wrote the video ``name``; if it was ``wanted`` and not written (no
    renderer), an older one it would have replaced is removed."""
    written = str(summary.get("video") or "").startswith(name)
    if wanted and not written:
        remove_stale(out, [name])
    return written
