"""What a campaign found: ``summary.json``, ``table.md`` and, for pushes bisected on their
impulse, ``map.png`` (the survival map: push direction x push phase, coloured by the
largest impulse survived), all from the points' rows (so the same after a resume).

Points that differ only in ``seed`` are one line of the table: how many of the seeds
fell, and the means of the others' figures.
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from shortcycle.campaign.runner import PointState
from shortcycle.campaign.spec import Campaign
from shortcycle.output import finished, write_summary


def point_result(campaign: Campaign, state: PointState) -> dict[str, Any]:
    """One point's figures: its grid values, its runs, and either the bisection's answer or
    the run's outcome."""
    values = {k: v for k, v in state.point.values}
    result: dict[str, Any] = {**values, "runs": len(state.rows)}
    phases = [float(r["push_phase"]) for r in state.rows if r.get("push_phase")]
    result["push_phase"] = phases[0] if phases else None
    if state.point.pushes:  # the first push's time [s] and direction [deg] in (-180, 180]
        first = state.point.pushes[0]
        angle = first.direction % 360.0
        result["push_time_s"] = first.t
        result["push_direction_deg"] = angle - 360.0 if angle > 180.0 else angle
        # what else the pushes are: the first one's duration, and the pushes after it
        others = "; ".join(
            f"{p.t:g}:{p.impulse:g}:{p.direction:g}:{p.duration:g}" for p in state.point.pushes[1:]
        )
        result["push_shape"] = f"{first.duration:g} s" + (f", then {others}" if others else "")
    if campaign.bisect is not None:
        outcomes = state.outcomes
        done = campaign.bisect.next_value(outcomes) is None
        result["largest_survived"] = campaign.bisect.answer(outcomes) if done else None
        result["survived_any"] = any(outcomes.values()) if outcomes else None
        return result
    row = state.rows[-1] if state.rows else None
    result["fell"] = None if row is None else row["fell"] == "true"
    for name in ("fall_time_s", "distance_m", "displacement_m", "zmp_rms_x_m", "zmp_rms_y_m"):
        result[name] = _number(row.get(name)) if row else None
    result["adjustments"] = int(row["adjustments"]) if row else None
    return result


def _number(text: str | None) -> float | None:
    return float(text) if text else None


def summarise(
    campaign: Campaign, states: list[PointState], out: Path, executor: str, workers: int, wall_s: float
) -> dict[str, Any]:
    """Write ``summary.json``, ``table.md`` and (where it applies) ``map.png``; return the
    summary."""
    results = [point_result(campaign, s) for s in states]
    rows = [r for s in states for r in s.rows]
    machine_s = sum(float(r["wall_s"]) for r in rows)
    summary: dict[str, Any] = {
        "campaign": campaign.name,
        "description": campaign.description,
        "robot": campaign.robot,
        "grid_keys": list(campaign.grid_keys),
        "bisect": None if campaign.bisect is None else vars(campaign.bisect),
        "points": len(states),
        "points_done": sum(1 for s in states if not s.next_value(campaign)[0]),
        "runs": len(rows),
        "executor": executor,
        "workers": workers,
        "wall_s": wall_s,
        "machine_hours": machine_s / 3600.0,
        "results": results,
    }
    maps = survival_maps(campaign, results)
    if maps:
        summary["adjustment_ratio"] = adjustment_ratios(maps)
    write_summary(summary, out)
    with finished(out / "table.md") as part:  # whole or not at all
        part.write_text(table(campaign, results))
    if maps:
        plot_maps(maps, campaign, out / "map.png")
    return summary


def _label(value: Any) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    return "-" if value in (None, "") else str(value)


def table(campaign: Campaign, results: list[dict[str, Any]]) -> str:
    """The results as a Markdown table (points differing only in ``seed`` on one line)."""
    keys = [k for k in campaign.grid_keys if k != "seed"]
    groups: dict[tuple[Any, ...], list[dict[str, Any]]] = defaultdict(list)
    for r in results:
        groups[tuple(r.get(k) for k in keys)].append(r)
    seeds = "seed" in campaign.grid_keys
    if campaign.bisect is not None:
        head = [*keys, f"largest {campaign.bisect.key} survived", "runs"]
    else:
        head = [*keys, "fell" + (" (of the seeds)" if seeds else ""), "fall time [s]", "from the start [m]"]
        head += ["ZMP RMS x / y [mm]", "adjustments"]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for values, members in groups.items():
        cells = [_label(v) for v in values]
        if campaign.bisect is not None:
            found = [_answer(m, campaign.bisect.high) for m in members if m["largest_survived"] is not None]
            cells.append(" / ".join(found) if found else "(not done)")
            cells.append(str(sum(m["runs"] for m in members)))
        else:
            done = [m for m in members if m["fell"] is not None]
            falls = [m for m in done if m["fell"]]
            cells.append(f"{len(falls)}/{len(done)}" if seeds or len(done) != 1 else _label(bool(falls)))
            cells.append(" ".join(_fall_time(m) for m in falls) or "-")
            cells.append(_mean(done, "displacement_m", 1.0, "{:.2f}"))
            cells.append(
                _mean(done, "zmp_rms_x_m", 1e3, "{:.1f}") + " / " + _mean(done, "zmp_rms_y_m", 1e3, "{:.1f}")
            )
            cells.append(_mean(done, "adjustments", 1.0, "{:.0f}"))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _answer(member: dict[str, Any], high: float) -> str:
    """A bisection's answer as the table shows it: ``≥`` where the search's top was survived
    (as the map shows it), "(all fell)" where every value tried fell (``low`` is taken as
    survived, not simulated)."""
    value = member["largest_survived"]
    if value >= high:
        return f"≥{value:g}"
    return f"{value:g} (all fell)" if member.get("survived_any") is False else f"{value:g}"


def _fall_time(member: dict[str, Any]) -> str:
    """When a run fell [s], or "stopped" for one that ended without falling (its generation
    could not go on: it counts as fallen, it did not walk on)."""
    t = member["fall_time_s"]
    return "stopped" if t is None else f"{t:.2f}"


def _mean(members: list[dict[str, Any]], key: str, scale: float, fmt: str) -> str:
    values = [m[key] for m in members if m.get(key) is not None]
    return fmt.format(scale * float(np.mean(values))) if values else "-"


# -- survival maps ---------------------------------------------------------------------------


def has_map(campaign: Campaign) -> bool:
    """Whether the campaign has survival maps: pushes in its grid, bisected on their impulse."""
    return (
        campaign.bisect is not None and campaign.bisect.key == "push.impulse" and "push" in campaign.grid_keys
    )


def survival_maps(campaign: Campaign, results: list[dict[str, Any]]) -> dict[tuple[Any, ...], dict[str, Any]]:
    """For a campaign bisecting ``push.impulse``: one map per combination of the other grid
    values (but ``push``) and of what the pushes are beyond the first one's time and
    direction (``push_shape``, where they differ), {directions [deg], times [s], phases,
    largest [direction x time]}."""
    if not has_map(campaign):
        return {}
    others = [k for k in campaign.grid_keys if k != "push"]
    # pushes that differ in more than their first one's time and direction (its duration, a
    # second push) are other maps: one cell holds one point (they were drawn into one)
    if len({r.get("push_shape") for r in results}) > 1:
        others.append("push_shape")
    panels: dict[tuple[Any, ...], list[dict[str, Any]]] = defaultdict(list)
    for r in results:
        panels[tuple((k, r.get(k)) for k in others)].append(r)
    maps = {}
    for panel, members in panels.items():
        directions = sorted({m["push_direction_deg"] for m in members})
        times = sorted({m["push_time_s"] for m in members})
        largest = np.full((len(directions), len(times)), np.nan)
        phases: list[float | None] = [None] * len(times)
        for m in members:
            i, j = directions.index(m["push_direction_deg"]), times.index(m["push_time_s"])
            if m["largest_survived"] is not None:
                largest[i, j] = m["largest_survived"]
            phases[j] = m["push_phase"] if phases[j] is None else phases[j]
        maps[panel] = {"directions": directions, "times": times, "phases": phases, "largest": largest}
    return maps


def adjustment_ratios(maps: dict[tuple[Any, ...], dict[str, Any]]) -> list[dict[str, Any]]:
    """Per direction, the largest impulse survived with the adjustment over without it,
    for each pair of maps differing only in ``adjust``: the ratio of the phases' means,
    and of their smallest (the push a user can count on whatever the phase)."""
    ratios = []
    for panel, with_map in maps.items():
        values = dict(panel)
        if values.get("adjust") is not True:
            continue
        other = tuple((k, False if k == "adjust" else v) for k, v in panel)
        without_map = maps.get(other)
        if without_map is None or without_map["directions"] != with_map["directions"]:
            continue
        for i, direction in enumerate(with_map["directions"]):
            a, b = with_map["largest"][i], without_map["largest"][i]
            ratios.append(
                {
                    **{k: v for k, v in values.items() if k != "adjust"},
                    "direction_deg": direction,
                    "with_mean_Ns": float(np.nanmean(a)) if np.isfinite(a).any() else None,
                    "without_mean_Ns": float(np.nanmean(b)) if np.isfinite(b).any() else None,
                    "ratio_of_means": _ratio(np.nanmean(a), np.nanmean(b)),
                    "ratio_of_smallest": _ratio(np.nanmin(a), np.nanmin(b)),
                }
            )
    return ratios


def _ratio(a: float, b: float) -> float | None:
    if not (math.isfinite(a) and math.isfinite(b)) or b <= 0.0:
        return None
    return float(a / b)


def plot_maps(maps: dict[tuple[Any, ...], dict[str, Any]], campaign: Campaign, path: Path) -> None:
    """The survival maps side by side, one panel per map."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from shortcycle.plotting import save_figure

    panels = list(maps)
    ncols = 2 if len(panels) > 1 else 1
    nrows = math.ceil(len(panels) / ncols)
    vmax = max(
        float(np.nanmax(m["largest"])) if np.isfinite(m["largest"]).any() else 1.0 for m in maps.values()
    )
    fig, axes = plt.subplots(
        nrows, ncols, figsize=(6.0 * ncols, 4.4 * nrows + 1.0), squeeze=False, layout="constrained"
    )
    high = campaign.bisect.high if campaign.bisect is not None else math.inf
    image = None
    for ax, panel in zip(axes.flat, panels, strict=False):
        m = maps[panel]
        image = ax.imshow(m["largest"], origin="lower", aspect="auto", cmap="viridis", vmin=0.0, vmax=vmax)
        for (i, j), value in np.ndenumerate(m["largest"]):
            text = "?" if not math.isfinite(value) else f"{'≥' if value >= high else ''}{value:g}"
            ax.text(
                j, i, text, ha="center", va="center", color="w" if value < 0.6 * vmax else "k", fontsize=8
            )
        ax.set_yticks(range(len(m["directions"])), [f"{d:g}" for d in m["directions"]])
        ax.set_xticks(
            range(len(m["times"])),
            [
                f"{t:g} s\n{'' if p is None else f'{p:.2f}'}"
                for t, p in zip(m["times"], m["phases"], strict=True)
            ],
        )
        ax.set_ylabel("push direction [deg] (0 = +x, 90 = +y)")
        ax.set_xlabel("push time, and phase in the step (0 = lift-off)")
        ax.set_title(", ".join(f"{k} {_label(v)}" for k, v in panel), fontsize=9)
    for ax in list(axes.flat)[len(panels) :]:
        ax.axis("off")
    if image is not None:
        fig.colorbar(image, ax=axes, label="largest impulse survived [N s] (≥: the search's top)", shrink=0.8)
    fig.suptitle(f"{campaign.name}: largest push survived ({campaign.robot})")
    save_figure(fig, path)
