"""Scenario campaigns: thousands of random scenes, generated, run and judged (docs/campaign.md).

    usv-companion campaign generate --seed 1 --count 2000 --out scenes/
    usv-companion campaign run scenes/ --out results/ [--workers K | --scheduler ADDRESS]
    usv-companion campaign report results/

- `vessels`: the vessel profiles scenes are drawn for (the paper's USV, point and hull judged,
  and a 2 m workboat);
- `families`: the scene families and their parameter ranges;
- `feasibility`: the checks every scene passes before it is written;
- `generate`: seeded, byte-identical scene files;
- `runner`: one scene with and without its obstacles, judged, as a result record;
- `executors`: local processes or a Dask cluster, resumable, with a progress line;
- `report`: the markdown report, the JSON summary and the plots.
"""
