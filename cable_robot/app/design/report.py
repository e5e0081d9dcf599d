"""What ``cable-robot design`` shows: the summary, the before/after table and the figures."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..sweep.worker import outcome


def _certified(cert: dict | None) -> dict:
    """The fields of one design's certificate (both methods' DLCC, static capacity, tension)."""
    if not cert:
        return {}
    s = cert["summary"]
    status, reason = outcome(s)
    return {"indirect_kg": s["indirect_kg"], "indirect_upper_kg": s["indirect_upper_kg"],
            "indirect_status": s["indirect_status"], "direct_certified_kg": s["direct_kg"],
            "direct_certified_status": s["direct_status"], "static_capacity_kg": s["static_capacity_kg"],
            "min_tension_N": s.get("indirect_min_tension_N", s.get("direct_min_tension_N")),
            "relative_difference": s["relative_difference"], "certificate": status, "certificate_reason": reason}


def summary(robot, space, options, results: dict, chosen: str | None, cert: dict, agreement: float) -> dict:
    """The design's summary: the optimisers' results, the two designs and their certificates.

    ``success``: a design was found, an optimiser converged (the best design may be the other
    one's, e.g. CMA-ES stopped at its cap a little above the NLP's optimum), the two optima
    agree within ``agreement`` where both ran, and, when certified, both methods agree on the
    best design's DLCC within ``agreement`` (the sweep's ``ok``).
    """
    opt = {}
    for name, r in results.items():
        opt[name] = {"success": r.success, "status": r.status.name, "message": r.message,
                     "parameters": space.named(r.p), "direct_kg": r.best.objective_kg, "move_kg": list(r.best.move_kg),
                     "nlp_kg": r.nlp_kg, "evaluations": r.evaluations, "wall_s": r.wall_s}
    agree = None
    if len(results) == 2 and all(r.best.feasible for r in results.values()):
        a, b = (r.best.objective_kg for r in results.values())
        agree = abs(a - b) <= agreement * max(abs(a), abs(b))
    first = next(iter(results.values()))
    own = first.own or first.start
    a0, b0 = robot.structure.base_anchor_positions, robot.structure.platform_anchor_positions
    before = {"parameters": {p.name: p.own for p in space.parameters}, "feasible": own.feasible,
              "direct_kg": own.objective_kg if own.feasible else None, "move_kg": list(own.move_kg),
              "base_anchors": a0.tolist(), "platform_anchors": b0.tolist(), **_certified(cert.get("before"))}
    after = None if chosen is None else {"parameters": space.named(results[chosen].p),
                                         "direct_kg": results[chosen].best.objective_kg,
                                         "move_kg": list(results[chosen].best.move_kg),
                                         "base_anchors": space.anchors(results[chosen].p)[0].tolist(),
                                         "platform_anchors": space.anchors(results[chosen].p)[1].tolist(),
                                         **_certified(cert.get("after"))}
    converged = [k for k, r in results.items() if r.success]
    if chosen is None:
        ok, msg = False, next(iter(results.values())).message
    elif not converged:
        ok, msg = False, results[chosen].message
    elif cert and after.get("certificate") != "ok":
        ok, msg = False, f"the optimum's certificate failed: {after.get('certificate_reason')}"
    elif agree is False:
        ok, msg = False, "the two optimisers' optima are more than 1 % apart in DLCC"
    elif before["direct_kg"] is None:
        ok, msg = True, (f"{after['direct_kg']:.3f} kg; the robot's own design is infeasible in this space "
                         f"({own.message}); the design of {chosen}")
    else:
        gain = after["direct_kg"] - before["direct_kg"]
        ok, msg = True, (f"{after['direct_kg']:.3f} kg against {before['direct_kg']:.3f} kg at the robot's own design "
                         f"({gain:+.3f} kg, {100 * gain / before['direct_kg']:+.1f} %, direct NLP; the design of "
                         f"{chosen}" + (")" if cert else "; not certified: --no-certify)"))
    return {"robot": robot.name, "design_file": space.source, "kind": space.kind, "parameters": space.names,
            "bounds": {n: [p.lower, p.upper] for n, p in zip(space.names, space.parameters)},
            "fixed": dict(space.fixed), "pairs": {k: [list(g) for g in v] for k, v in space.pairs.items()},
            "moves": [{"x0": list(m.x0), "xf": list(m.xf), "tf": m.tf, "weight": m.weight} for m in space.moves],
            "combine": space.combine, "model": options.kind, "stiffness": options.stiffness,
            "boundary": options.boundary, "tension": options.tension, "intervals": options.intervals,
            "optimisers": opt, "optimisers_agree": agree, "chosen": chosen,
            "certified_move": None if not cert else {"x0": list(space.moves[0].x0), "xf": list(space.moves[0].xf),
                                                     "tf": space.moves[0].tf},
            "before": before, "after": after, "success": ok, "message": msg}


def _kg(v) -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.3f}"


def table(s: dict) -> str:
    """The before/after table and the optimisers' lines, as text."""
    lines = [f"design of {s['robot']} ({s['design_file']}): {s['model']}"
             + (f" K={s['stiffness']:g}" if s["stiffness"] else "") + f", {s['boundary']}, tension "
             + ("required" if s["tension"] else "not required")]
    cols = ["", "before", "after"]
    rows = [(n, f"{s['before']['parameters'][n]:.4g}", "-" if s["after"] is None else f"{s['after']['parameters'][n]:.4g}")
            for n in s["parameters"]]
    keys = [("direct_kg", "direct DLCC, search [kg]")]
    if len(s["moves"]) > 1:
        keys[0] = ("direct_kg", f"direct DLCC, search, {s['combine']} of moves [kg]")
    for key, label in keys + [("indirect_kg", "indirect DLCC [kg]"), ("direct_certified_kg", "direct DLCC, certified [kg]"),
                              ("static_capacity_kg", "static capacity [kg]"), ("min_tension_N", "min tension [N]")]:
        rows.append((label, _kg(s["before"].get(key)) if s["before"].get("feasible", True) else "infeasible",
                     "-" if s["after"] is None else _kg(s["after"].get(key))))
    if len(s["moves"]) > 1:
        for j in range(len(s["moves"])):
            rows.append((f"  move {j + 1} direct [kg]", _kg((s["before"]["move_kg"] or [None] * (j + 1))[j]),
                         "-" if s["after"] is None else _kg(s["after"]["move_kg"][j])))
    if s["after"] is not None and "certificate" in s["after"]:
        rows.append(("certificate", s["before"].get("certificate", "-"), s["after"]["certificate"]))
    w = [max(len(str(r[i])) for r in rows + [tuple(cols)]) for i in range(3)]
    lines.append("  ".join(c.ljust(w[i]) if i == 0 else c.rjust(w[i]) for i, c in enumerate(cols)))
    lines += ["  ".join(str(c).ljust(w[i]) if i == 0 else str(c).rjust(w[i]) for i, c in enumerate(r)) for r in rows]
    for name, o in s["optimisers"].items():
        work = "one NLP" if name == "gradient" else f"{o['evaluations']} candidates"
        lines.append(f"{name}: {o['status']} ({work}, {o['wall_s']:.0f} s): {o['message']}")
    if s["optimisers_agree"] is not None:
        lines.append("optimisers agree within 1 %: " + ("yes" if s["optimisers_agree"] else "NO"))
    lines.append(("ok: " if s["success"] else "NOT ok: ") + s["message"])
    return "\n".join(lines)


def _draw(ax, robot, base, plat, X, axes: tuple[int, int], style: dict, label: str) -> None:
    """The cables of one geometry at pose X, projected on two base axes."""
    cand = robot.with_geometry(base, plat) if base is not None else robot
    a, c = (np.asarray(v) for v in cand.kinematics.anchors(np.asarray(X, float)))
    i, j = axes
    sign = -1.0 if j == 2 else 1.0  # z_B points down: the side view shows height up
    for k in range(a.shape[1]):
        ax.plot([a[i, k], c[i, k]], [sign * a[j, k], sign * c[j, k]], **style, label=label if k == 0 else None)
    ax.plot(a[i], sign * a[j], "o", color=style["color"], ms=5)
    ring = np.r_[np.arange(c.shape[1]), 0]
    ax.plot(c[i, ring], sign * c[j, ring], "-", color=style["color"], lw=0.8, alpha=0.6)


def write_figures(robot, space, results: dict, chosen: str | None, out: Path) -> list[Path]:
    """``figures/design_geometry.png`` (both designs from above and from the side, the cables at
    the first move's start pose) and ``figures/design_history.png`` (the convergence)."""
    from ..figures import pyplot, save_figure

    plt = pyplot()
    folder = Path(out) / "figures"
    written = []
    move = space.moves[0]
    X0 = np.asarray(move.x0, float)
    fig, axs = plt.subplots(1, 2, figsize=(11, 5))
    own = (robot.structure.base_anchor_positions, robot.structure.platform_anchor_positions)
    designs = [("robot's own", own, {"color": "0.55", "lw": 1.0, "ls": "--"})]
    if chosen is not None:
        designs.append((f"optimised ({chosen})", space.anchors(results[chosen].p), {"color": "C3", "lw": 1.4, "ls": "-"}))
    for ax, axes, title in ((axs[0], (0, 1), "from above (x-y of B)"), (axs[1], (0, 2), "from the side (x, height)")):
        for label, (a, b), style in designs:
            _draw(ax, robot, a, b, X0, axes, style, label)
        ax.set_title(title)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]" if axes[1] == 1 else "-z [m] (up)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    fig.legend(*axs[0].get_legend_handles_labels(), loc="lower center", ncol=2, fontsize=9)  # off the anchors
    fig.subplots_adjust(bottom=0.17)
    fig.suptitle(f"{robot.name}: anchor geometry at the start pose of the move")
    written.append(save_figure(fig, folder / "design_geometry.png"))
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for k, (name, r) in enumerate(results.items()):
        vals = [h.get("objective_kg") for h in r.history]
        vals = [np.nan if v is None else v for v in vals]
        x = np.arange(1, len(vals) + 1)
        if name == "gradient":  # IPOPT's iterates need not be feasible: no running best
            ax.plot(x, vals, "o-", ms=3.5, color=f"C{k}", label="gradient: start, NLP iterates, optimum")
            continue
        ax.plot(x, vals, "o", ms=3.5, color=f"C{k}", alpha=0.6, label=f"{name}: each evaluation")
        best = np.fmax.accumulate(np.nan_to_num(vals, nan=-np.inf))
        ax.plot(x, np.where(np.isfinite(best), best, np.nan), "-", color=f"C{k}", label=f"{name}: best so far")
    if not any(np.isfinite([v for h in r.history for v in [h.get("objective_kg")] if v is not None]).any()
               for r in results.values()):
        ax.text(0.5, 0.5, "no feasible candidate", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel("evaluation (CMA-ES: candidate; gradient: start, IPOPT iterates, optimum re-solved)")
    ax.set_ylabel("direct DLCC [kg]")
    ax.set_title(f"{robot.name}: design convergence")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    written.append(save_figure(fig, folder / "design_history.png"))
    plt.close(fig)
    return written
