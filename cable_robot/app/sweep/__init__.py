"""Design sweeps: the DLCC over robots x stiffness x duration x boundary, on Dask (docs/sweep.md).

- :mod:`.points`: the grid of points;
- :mod:`.worker`: one point, found the way the study finds it, and its verdict;
- :mod:`.run`: the points as Dask tasks (:func:`.run.sweep`, :func:`.run.run_sweep`);
- :mod:`.store`: the Parquet table of finished points;
- :mod:`.report`: figures, recording and text table;
- :mod:`.command`: ``cable-robot sweep``.
"""
