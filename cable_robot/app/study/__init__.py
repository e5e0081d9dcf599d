"""The paper's study on one robot (``cable-robot paper``; docs/commands.md).

- :mod:`.run`: the jobs (13 kg paths, each DLCC by both methods, the verification) and
  :func:`.run.run_study`, in one process or on a Dask cluster;
- :mod:`.config`: :class:`.config.StudyConfig`, what the study computes and how precisely;
- :mod:`.result`: :class:`.result.StudyResult`, its table, checks and JSON summary;
- :mod:`.report`: its files (summary, table, paths, figures).
"""
