"""The application layer: what users run, built on the solvers.

- :mod:`cable_robot.app.cli`: the ``cable-robot`` command line (parser, signals, exit statuses).
- :mod:`cable_robot.app.commands`, :mod:`cable_robot.app.info`: what its subcommands do.
- :mod:`cable_robot.app.argtypes`: range checks of the numeric options, at parse time.
- :mod:`cable_robot.app.exitcodes`: the exit statuses, in one place.
- :mod:`cable_robot.app.diagnosis`: why a request is infeasible (static capacity hints).
- :mod:`cable_robot.app.study.run`, :mod:`cable_robot.app.study.config`, :mod:`cable_robot.app.study.result`:
  the paper's study (paths, DLCC table, verification), its configuration and its result.
- :mod:`cable_robot.app.study.report`: the study's files (summary, table, paths, figures).
- :mod:`cable_robot.app.figures`: the paper's figures as PNG.
- :mod:`cable_robot.app.recording`: rerun recordings, written and read back.
- :mod:`cable_robot.app.sweep.run`: design sweeps (the DLCC over robots x stiffness x duration x
  boundary) on Dask, with :mod:`~cable_robot.app.sweep.points` (the grid),
  :mod:`~cable_robot.app.sweep.worker` (one point), :mod:`~cable_robot.app.sweep.store` (the
  parquet table), :mod:`~cable_robot.app.sweep.report` (figures, recording, text table) and
  :mod:`~cable_robot.app.sweep.command` (``cable-robot sweep``).
- :mod:`cable_robot.app.cluster`: the Dask client (local cluster or a scheduler's address)
  that sweeps and the study run on; :mod:`cable_robot.app.robot_spec`: a robot file as a
  value a worker can load.
"""
