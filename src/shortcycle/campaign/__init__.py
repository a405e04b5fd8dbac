"""Campaigns: many closed-loop runs over a grid of pushes, perturbations and settings, on a
local process pool or a Ray cluster, resumable, summarised as a table and survival maps
(``shortcycle campaign``).

- :mod:`~shortcycle.campaign.spec`: the campaign file, its grid and bisection;
- :mod:`~shortcycle.campaign.run`: one run, as a worker executes it;
- :mod:`~shortcycle.campaign.executors`: this process, a process pool, Ray;
- :mod:`~shortcycle.campaign.runner`: the runs into ``runs.csv``, resumed from it;
- :mod:`~shortcycle.campaign.report`: ``summary.json``, ``table.md``, ``map.png``.
"""
