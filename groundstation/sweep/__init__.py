"""Parameter sweeps (``hover-gs sweep``, issue 16 item 4; docs/sweeps.md).

A sweep is a mission, a grid of settings (the cartesian product of axes, each axis one parameter or a linked
group of parameters set together) and a list of seeds.  Every grid point x seed is one lockstep run of the
mission through the same driver as ``hover-gs sim`` (:func:`groundstation.runs.driver.run_one`), in worker
processes (:mod:`.engine`) or on a Dask cluster (:mod:`.cluster`); the rows go to ``sweep.csv``,
``sweep.md`` and ``sweep.png`` (:mod:`.output`).

* :mod:`.grid` — ``--set NAME=V1,V2`` and ``--seeds 1-10`` parsing, what a name sets in a mission document,
  and the validation of every grid point through the mission loader before anything runs;
* :mod:`.spec` — sweep definitions (``missions/sweeps/*.toml``);
* :mod:`.figures` — study figures computed from a run's trace rows beside its metrics (``figures = "..."``);
* :mod:`.engine` — the run of one task and the worker pool;
* :mod:`.output` — the CSV, the markdown table and the plot.
"""
