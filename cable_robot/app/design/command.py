"""``cable-robot design``: the anchor geometry that carries the most (docs/design.md).

Reads a design file (:mod:`cable_robot.design.load`; default: the bundled robot's base
anchors on their circle), optimises the geometry for the direct DLCC of its moves with
the gradient NLP, CMA-ES, or both (each the other's check), writes the best design as a
robot (``OUT/<name>.urdf`` + ``.toml``, which ``info`` and ``paper`` load as they are),
then certifies it: the DLCC of the robot's own design and of the optimum by both methods
(the indirect TPBVP bisection and the direct NLP, as the study computes them). It prints
the before/after table (``--json``: one object), then writes ``OUT/design.json``,
``OUT/history.json``, the figures (both geometries from above and from the side, and the
convergence) and ``design.rrd`` (the optimised robot's path at its DLCC). Exit status: 0
when a design was found and certified (both methods within 1 %); 1 when the optimiser did
not converge, found nothing feasible, or the certificate failed; 2 for bad input; 3 when a
result could not be written (it is printed first).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from ...atomic import dumps, write_text_atomic
from .. import exitcodes
from ..command_support import check_out, combined, deferred, precompile_for, progress, record, rerun_path, save


def default_design_path() -> Path:
    """The bundled design file: the default robot's base anchors on their circle."""
    from ...config import default_robot_path

    return default_robot_path().parent / "designs" / "default_robot_circle.toml"


def certify(robot, options, say, tol: float = 0.1) -> dict:
    """The DLCC of ``robot`` by both methods, as the study computes it (direct NLP, then the
    indirect bisection seeded next to it, to ``tol`` [kg]): the study table's summary of that row."""
    from ..study.run import StudyConfig, StudyContext
    from ..sweep.worker import start_payload

    payload = start_payload(robot)
    cfg = StudyConfig(payload=payload, stiffnesses=(), verify=False, tension=options.tension,
                      intervals=options.intervals, tol=tol)
    ctx = StudyContext(robot, cfg, lambda m: say("  " + m))
    label = "rigid" if options.kind == "rigid" else f"K={options.stiffness:g}"
    row, _ = ctx.capacity(label, options.kind, options.stiffness, options.boundary)
    s = row.summary()
    best = row.indirect.best if row.indirect.best is not None else row.same_direct.best
    return {"summary": s, "path": best}


def cmd_design(args) -> int:
    from ...codegen.loader import load_robot
    from ...config import robot_files
    from ...design import design_space, design_texts, read_design_file, write_design
    from ...errors import ParameterError
    from ...solvers.design import (OWN, DesignOptions, candidate_robot, gradient_unsupported, optimise_cmaes,
                                   optimise_gradient)
    from ..sweep.worker import AGREEMENT
    from . import report

    say = progress(args.quiet)
    optimisers = _check_options(args)
    path = args.design or default_design_path()
    data, robot_path = read_design_file(path)
    robot = load_robot(args.robot or robot_path, progress=say)
    space = design_space(data, robot, source=str(path))
    if "gradient" in optimisers and gradient_unsupported(robot, space):
        raise ParameterError(gradient_unsupported(robot, space), value=args.optimiser, name="--optimiser")
    stiffness = (args.stiffness if args.stiffness is not None else float(robot.drives.array("stiffness")[0])) \
        if args.model == "flexible" else None
    options = DesignOptions(kind=args.model, stiffness=stiffness,
                            boundary=args.boundary, intervals=args.intervals, tension=args.tension == "on")
    check_out(args.out)
    max_evaluations = args.max_evaluations or 60 * space.size
    say(f"cable-robot design: {space.size} parameter{'s' if space.size != 1 else ''} ({', '.join(space.names)}) of "
        f"{robot.name}, "
        f"{len(space.moves)} move{'s' if len(space.moves) != 1 else ''}, by {' and '.join(optimisers)}; "
        f"results go to {args.out}/")
    precompile_for(robot, [options.kind], [options.boundary], say, direct=True)
    results, evaluator = {}, None
    for name in optimisers:
        if name == "gradient":
            results[name] = optimise_gradient(robot, space, options, progress=say)
        elif args.evaluate == "here":
            results[name] = optimise_cmaes(robot, space, options, progress=say, max_evaluations=max_evaluations,
                                           seed=args.seed, popsize=args.popsize)
        else:
            results[name], evaluator = _cmaes_on_sweep(args, robot, space, options, robot_path, max_evaluations, say)
            if results[name] is None:
                return exitcodes.INTERRUPTED if evaluator == "interrupted" else exitcodes.FAILED
        say(f"cable-robot design: {name}: {results[name].status.name}: {results[name].message} "
            f"({results[name].wall_s:.0f} s)")
    feasible = {k: r for k, r in results.items() if r.best.feasible}
    chosen = max(feasible, key=lambda k: feasible[k].best.objective_kg) if feasible else None
    cert = {}
    if chosen is not None and not args.no_certify:
        before = candidate_robot(robot, space, OWN)  # the first move's robots
        after = candidate_robot(robot, space, results[chosen].p).with_geometry(name=args.name)
        for label, rob in (("before", before), ("after", after)):
            say(f"cable-robot design: certifying the {label} design (both methods)")
            cert[label] = {**certify(rob, options, say, args.tol), "robot": rob}
    summary = report.summary(robot, space, options, results, chosen, cert, AGREEMENT)
    print(dumps(summary) if args.json else report.table(summary), flush=True)  # printed before it is saved
    unsaved = None
    if chosen is not None:
        toml_path, _, urdf_path = robot_files(args.robot or robot_path)
        urdf_text, toml_text = design_texts(
            robot, *space.anchors(results[chosen].p), args.name, toml_text=toml_path.read_text(),
            urdf_text=urdf_path.read_text(),
            note=f"Design space {path}, optimiser {chosen}: direct DLCC {results[chosen].best.objective_kg:.3f} kg.")
        unsaved = deferred(lambda: save(f"the optimised robot into {args.out}", lambda: summary.update(
            robot_file=str(write_design(args.out, args.name, urdf_text, toml_text)))))
    unsaved = combined(unsaved, deferred(lambda: save(f"the design into {args.out}", lambda: (
        write_text_atomic(args.out / "design.json", dumps(summary) + "\n"),
        write_text_atomic(args.out / "history.json", dumps({**{k: list(r.history) for k, r in results.items()},
                                                            **({"cmaes_points": evaluator.records} if evaluator else {})})
                          + "\n")))))
    if not args.no_figures:
        figs: list = []
        unsaved = combined(unsaved, deferred(lambda: save(f"the figures into {args.out / 'figures'}", lambda: figs.extend(
            report.write_figures(robot, space, results, chosen, args.out)))))
        if figs:
            say(f"cable-robot design: wrote {len(figs)} figures into {args.out / 'figures'}")
    if args.no_certify and not args.no_rerun:
        say("cable-robot design: no recording: --no-certify computes no certified path to record")
    if cert.get("after", {}).get("path") is not None:
        from ..recording import record_trajectory

        unsaved = combined(unsaved, deferred(lambda: record(
            say, "the optimised robot's path at its DLCC",
            lambda p: record_trajectory(cert["after"]["robot"], cert["after"]["path"], p),
            rerun_path(args, "design.rrd"))))
    if unsaved is not None:
        raise unsaved
    if not summary["success"]:
        print(f"cable-robot design: {summary['message']}", file=sys.stderr)
        return exitcodes.FAILED
    return exitcodes.OK


def _check_options(args) -> list[str]:
    """The optimisers of ``--optimiser``, after the checks of the options that need no robot (one
    line and exit 2 before any work: a bad name, an option that does not apply)."""
    import re

    from ...errors import ParameterError

    optimisers = [o.strip() for o in args.optimiser.split(",") if o.strip()]
    if not optimisers or any(o not in ("gradient", "cmaes") for o in optimisers) or len(set(optimisers)) != len(optimisers):
        raise ParameterError(f"--optimiser takes gradient, cmaes or gradient,cmaes; got {args.optimiser!r}",
                             value=args.optimiser, name="--optimiser")
    if not re.fullmatch(r"[A-Za-z0-9_.-]+", args.name) or args.name in (".", ".."):
        raise ParameterError(f"--name {args.name!r}: the optimised robot's name and file stem; use letters, digits, "
                             "'_', '-' and '.'", value=args.name, name="--name")
    if args.stiffness is not None and args.model != "flexible":
        raise ParameterError(f"--stiffness {args.stiffness:g} applies to --model flexible, not {args.model}",
                             value=args.stiffness, name="--stiffness")
    if "cmaes" not in optimisers or args.evaluate != "sweep":
        given = [o for o, v in (("--scheduler", args.scheduler), ("--workers", args.workers)) if v is not None]
        if given or ("cmaes" not in optimisers and args.evaluate != "here"):
            what = ", ".join(given) or "--evaluate sweep"
            raise ParameterError(f"{what} applies to --optimiser cmaes with --evaluate sweep (the candidates on the "
                                 f"sweep engine); got --optimiser {args.optimiser} --evaluate {args.evaluate}",
                                 value=what, name=what)
    return optimisers


def _cmaes_on_sweep(args, robot, space, options, robot_path, max_evaluations, say):
    """CMA-ES with each generation on the sweep engine (:mod:`.candidates`): ``(result, evaluator)``,
    or ``(None, "interrupted" | "stopped")`` when a generation's sweep was interrupted or stopped."""
    from ...solvers.design import optimise_cmaes
    from ..cluster import client_for
    from ..sweep.worker import SweepSettings
    from .candidates import DesignInterrupted, SweepEvaluator

    settings = SweepSettings(intervals=options.intervals, tension=options.tension)
    workers = args.workers or os.cpu_count() or 1
    where = args.scheduler or f"a local Dask cluster of {workers} worker{'s' if workers != 1 else ''}"
    say(f"cable-robot design: CMA-ES candidates on the sweep engine ({where}); points go to "
        f"{args.out / 'candidates'}/")
    with client_for(args.scheduler, workers, say) as client:
        evaluator = SweepEvaluator(robot, space, options, args.robot or robot_path, args.out, client, settings, say,
                                   progress=not args.quiet, stop=getattr(args, "stop_requested", None))
        try:
            res = optimise_cmaes(robot, space, options, progress=say, max_evaluations=max_evaluations,
                                 seed=args.seed, popsize=args.popsize, evaluate_batch=evaluator)
        except DesignInterrupted as exc:
            print(f"cable-robot design: {exc}", file=sys.stderr)
            return None, "interrupted" if "interrupted" in str(exc) else "stopped"
    return res, evaluator


def add_parser(sub, add_rerun, add_tension, types) -> None:
    """Add the ``design`` subparser (called by :func:`cable_robot.app.cli.build_parser`)."""
    p = sub.add_parser("design", help="the anchor geometry that carries the most: a gradient NLP and CMA-ES over a "
                                      "design space, certified by both methods")
    p.add_argument("design", type=Path, nargs="?", default=None, metavar="DESIGN.toml",
                   help="the design space (docs/design.md; default: the bundled robot's base anchors on their circle)")
    p.add_argument("--robot", type=Path, default=None, metavar="ROBOT.toml",
                   help="the robot to vary (default: the design file's robot)")
    p.add_argument("--optimiser", default="gradient", metavar="gradient,cmaes",
                   help="gradient (one NLP), cmaes (derivative-free), or both, comma-separated (default: %(default)s)")
    p.add_argument("--model", choices=("rigid", "flexible"), default="rigid",
                   help="drive model whose DLCC is maximised (default: %(default)s; the gradient NLP of the flexible "
                        "model is slow to converge: prefer --optimiser cmaes there)")
    p.add_argument("--stiffness", type=types.positive_float("[N m/rad]"), default=None,
                   help="K of the flexible model [N m/rad] (default: the robot's)")
    p.add_argument("--boundary", choices=("rest", "hold"), default="rest",
                   help="capacity definition: rest (at rest at both ends) or hold (the motors hold the load at both "
                        "ends), docs/model.md section 5 (default: %(default)s)")
    p.add_argument("--intervals", type=types.intervals, default=types.DEFAULT_INTERVALS,
                   help="collocation intervals of the direct NLP (>= 4; default: %(default)s)")
    add_tension(p)
    p.add_argument("--max-evaluations", type=types.int_at_least(1, "evaluations"), default=None,
                   help="CMA-ES: cap on the candidates evaluated, checked after each generation (default: 60 per "
                        "parameter; the seven-parameter bundled space reached 0.5 %% of the NLP's optimum in 406)")
    p.add_argument("--popsize", type=types.int_at_least(2, "candidates"), default=None,
                   help="CMA-ES: candidates per generation (default: 4 + 3 ln d)")
    p.add_argument("--seed", type=types.int_at_least(1, "seed"), default=1, help="CMA-ES's seed (default: 1)")
    p.add_argument("--evaluate", choices=("here", "sweep"), default="here",
                   help="CMA-ES: each candidate's direct DLCC one by one in this process (here, the default: "
                        "about 2 s each on the bundled robot); or each generation on the sweep engine, on Dask, "
                        "resumable, every candidate certified by both methods (sweep: about 30 s of a worker each)")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="CMA-ES on the sweep engine: this running Dask cluster (default: a local one)")
    p.add_argument("--workers", type=types.int_at_least(1, "worker processes"), default=None,
                   help="CMA-ES on the sweep engine: worker processes of the local cluster (default: one per core)")
    p.add_argument("--name", default="optimised", help="the optimised robot's name and file stem "
                                                       "(default: %(default)s)")
    p.add_argument("--tol", type=types.positive_float("[kg]"), default=0.1,
                   help="bisection tolerance of the certificate's indirect DLCC [kg] (default: %(default)s)")
    p.add_argument("--no-certify", action="store_true",
                   help="skip the DLCC of both designs by both methods (and so the recording of the certified path); "
                        "the exit status then says whether the search succeeded")
    p.add_argument("--out", type=Path, default=Path("design"),
                   help="directory for the optimised robot, design.json, history.json, figures/ and design.rrd "
                        "(default: %(default)s)")
    p.add_argument("--no-figures", action="store_true", help="do not write the PNG figures")
    p.add_argument("--json", action="store_true", help="print one JSON summary object on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress messages on stderr")
    add_rerun(p, "design.rrd")
