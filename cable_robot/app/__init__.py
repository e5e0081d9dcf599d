"""The application layer: what users run, built on the solvers.

- :mod:`cable_robot.app.cli`: the ``cable-robot`` command line.
- :mod:`cable_robot.app.study`: the paper's study (paths, DLCC table, verification).
- :mod:`cable_robot.app.report`: the study's files (summary, table, paths, figures).
- :mod:`cable_robot.app.figures`: the paper's figures as PNG.
- :mod:`cable_robot.app.recording`: rerun recordings, written and read back.
"""
