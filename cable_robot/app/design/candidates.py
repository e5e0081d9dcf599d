"""CMA-ES candidates on the sweep engine: each geometry a robot file, each move a sweep point.

:class:`SweepEvaluator` is the ``evaluate_batch`` of
:func:`cable_robot.solvers.design.optimise_cmaes` that runs a generation on Dask: each
candidate is written as a robot (``OUT/candidates/<robot>-<hash>.toml`` + ``.urdf``), each of
its moves is a :class:`~..sweep.points.SweepPoint`, and :func:`~..sweep.run.run_sweep`
computes them (the direct NLP, then the indirect bisection, as every sweep point) into
``OUT/candidates/points.parquet``. So a generation has the sweep's progress bar, its Ctrl-C
and killed-worker handling, and every candidate is certified by both methods on the way. The
objective is the direct DLCC (the function the in-process search and the gradient NLP
maximise); the indirect one goes into the history beside it.

CMA-ES with a fixed seed asks for the same candidates again when it is told the same
objectives, and the store gives back the points it holds: a rerun of an interrupted design
recomputes nothing it finished. A candidate that breaks the space or loses its task poses is
scored here, without a point.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from ...errors import CableRobotError, ParameterError, PoseError


class DesignInterrupted(CableRobotError):
    """The sweep of a generation was interrupted (Ctrl-C) or stopped early; its finished points are kept."""


class SweepEvaluator:
    """Evaluate CMA-ES generations on the sweep engine (see the module docstring).

    Args:
        robot: The robot the space varies.
        space: The design space.
        options: :class:`cable_robot.solvers.design.DesignOptions`.
        robot_file: The robot's TOML file (its texts are the candidates' template).
        out: The design's output directory (candidates go to ``out/candidates``).
        executor: A Dask client (or executor) for every generation.
        settings: :class:`~..sweep.worker.SweepSettings` of the points.
        say: Message sink.
        progress: Show the sweep's progress bar.
        stop: Polled by the sweep; True stops it as Ctrl-C does.
    """

    def __init__(self, robot, space, options, robot_file: Path, out: Path, executor, settings, say, *,
                 progress: bool = False, stop=None) -> None:
        from ...config import robot_files

        toml_path, _, urdf_path = robot_files(robot_file)
        self.robot, self.space, self.options = robot, space, options
        self.toml_text, self.urdf_text = toml_path.read_text(), urdf_path.read_text()
        self.folder = Path(out) / "candidates"
        self.executor, self.settings, self.say = executor, settings, say
        self.progress, self.stop = progress, stop
        self.records: list[dict] = []

    def name(self, p) -> str:
        """The candidate robot's name: the robot's, and a hash of its parameters."""
        digest = hashlib.sha256(np.asarray(p, float).round(12).tobytes()).hexdigest()[:10]
        return f"{self.robot.name}-{digest}"

    def _points(self, p):
        """The candidate's sweep points (one per move), after writing its robot files."""
        from ...design import design_texts, write_design
        from ..sweep.points import RobotSpec, SweepPoint

        name = self.name(p)
        urdf, toml = design_texts(self.robot, *self.space.anchors(p), name, toml_text=self.toml_text,
                                  urdf_text=self.urdf_text, note=f"A CMA-ES candidate: {self.space.named(p)}.")
        spec = RobotSpec.read(write_design(self.folder, name, urdf, toml))
        task = self.robot.task
        kind_k = None if self.options.kind == "rigid" else float(self.options.stiffness)
        return [SweepPoint(robot=spec, stiffness=kind_k, tf=m.tf, boundary=self.options.boundary,
                           goal=None if tuple(m.xf) == tuple(task.xf) else m.xf,
                           start=None if tuple(m.x0) == tuple(task.x0) else m.x0) for m in self.space.moves]

    def __call__(self, ps) -> list:
        from ...solvers.design import Candidate, candidate_robot, combined, evaluate_design
        from ..sweep.run import run_sweep

        out: list = [None] * len(ps)
        todo = {}
        for i, p in enumerate(ps):
            try:
                for m in self.space.moves:
                    candidate_robot(self.robot, self.space, p, m)
            except (PoseError, ParameterError):  # scored here (minus the violation), no point
                out[i] = evaluate_design(self.robot, self.space, p, self.options)
                continue
            todo[i] = self._points(p)
        if todo:
            points = [pt for pts in todo.values() for pt in pts]
            res = run_sweep(points, self.executor, settings=self.settings, out=self.folder, progress=self.progress,
                            say=self.say, stop=self.stop)
            if res.interrupted or res.aborted:
                raise DesignInterrupted(res.aborted or "interrupted; the finished candidates are kept in "
                                        f"{self.folder}; rerun the same command to go on")
            records = {r["key"]: r for r in res.table.to_pylist()}
            for i, pts in todo.items():
                recs = [records.get(pt.key) for pt in pts]
                kg = [r["direct_kg"] if r and r.get("direct_status") == "OPTIMUM" and r.get("direct_kg") is not None
                      else 0.0 for r in recs]
                ok = all(r and r.get("direct_status") == "OPTIMUM" for r in recs)
                value = combined(self.space, kg)
                notes = "; ".join(f"move {j + 1}: {r['status'] if r else 'missing'}"
                                  + (f" ({r['error']})" if r and r.get("error") else "")
                                  for j, r in enumerate(recs) if not (r and r["status"] == "ok"))
                out[i] = Candidate(tuple(np.asarray(ps[i], float)), value, tuple(kg), True, ok, notes or "ok",
                                   float(sum((r or {}).get("wall_s") or 0.0 for r in recs)))
                self.records.extend({"candidate": self.name(ps[i]), **self.space.named(ps[i]),
                                     **{k: r.get(k) for k in ("status", "direct_kg", "indirect_kg", "indirect_upper_kg")}}
                                    for r in recs if r)
        return out
