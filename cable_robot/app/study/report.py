"""Write a paper study to a directory: summary.json, the trajectories and the figures.

Layout of ``out``::

    summary.json            the table's numbers, every search try, the checks, timings
    table.txt               the printed table
    paths/<name>.npz|.json  every trajectory (13 kg paths, DLCC optima, verification)
    figures/fig3_...png     the paper's Figs. 3-9 and a capacity chart

Every file is written atomically (temporary file, then ``os.replace``), so an
interrupted run leaves either the old file or the new one.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...atomic import write_json_atomic, write_text_atomic
from .config import PAPER_ROBOT
from .run import PAPER_DLCC_KG, StudyResult


def platform_positions(robot):
    """``position(x) -> (3, N)``: the platform origin in B [m] along states ``x`` of ``robot``
    (from its kinematics, so for any chain, not only one that starts with x, y, z)."""
    k = robot.kinematics.nx

    def position(x):
        x = np.asarray(x)
        return np.asarray(robot.kinematics.platform_pose.map(x.shape[1])(x[:k])[0])

    return position


def _name(label: str) -> str:
    return label.replace("=", "").replace(" ", "_").lower()


def write_figures(study: StudyResult, directory: str | Path, *, position=None) -> list[Path]:
    """The paper's figures for ``study`` as PNG files in ``directory``.

    - fig3: torques of all models at the comparison payload;
    - fig4: platform paths at the DLCC (`rest`) in XYZ;
    - fig5/fig6: torques with bounds at the DLCC, most flexible model / rigid;
    - fig7/fig8: tensions at the DLCC, most flexible model / rigid;
    - fig9: optimal-control vs inverse-dynamics torques;
    - capacity: DLCC per model, indirect vs direct vs the paper.

    Returns:
        The paths written.
    """
    from .. import figures as F

    d = Path(directory)
    cfg = study.config
    labels = [m[0] for m in cfg.models]
    soft = labels[-1]  # the most flexible model, K = 5 in the paper
    out = []
    out.append(F.save_figure(F.fig_torques_by_model(
        study.paths, f"Fig. 3: motor torques for {cfg.payload:g} kg (rest), rigid vs flexible drives"),
        d / "fig3_torques_13kg.png"))
    bnd = "rest" if "rest" in cfg.boundaries else cfg.boundaries[0]
    best = {}
    for m in labels:
        row = study.row(m, bnd)
        if row.indirect.best is not None:
            best[f"{m} ({row.indirect.dlcc:.2f} kg)"] = row.indirect.best
    if best:
        pos = position or (lambda x: x[:3])
        ends = np.asarray(pos(study.paths["rigid"].x))
        out.append(F.save_figure(F.fig_paths_xyz(
            best, f"Fig. 4: optimal paths at the DLCC ({bnd})", x0=ends[:, 0], xf=ends[:, -1], position=pos),
            d / "fig4_paths_xyz.png"))
    for fig_no, tfig_no, m in ((5, 7, soft), (6, 8, "rigid")):
        row = study.row(m, bnd)
        if row.indirect.best is None:
            continue
        res = row.indirect.best
        out.append(F.save_figure(F.fig_torques_with_bounds(
            res, f"Fig. {fig_no}: motor torques at the DLCC, {m}, {res.payload:.2f} kg ({bnd})"),
            d / f"fig{fig_no}_torques_dlcc_{_name(m)}.png"))
        out.append(F.save_figure(F.fig_tensions(
            res, f"Fig. {tfig_no}: cable tensions at the DLCC, {m}, {res.payload:.2f} kg ({bnd})"),
            d / f"fig{tfig_no}_tensions_dlcc_{_name(m)}.png"))
    v = study.verification
    if v is not None:
        out.append(F.save_figure(F.fig_verification(
            v.t, v.tau_oc, v.tau_id, f"Fig. 9: optimal control vs inverse dynamics, {cfg.verify_payload:g} kg, "
            f"K = {cfg.verify_stiffness:g} N m/rad"), d / "fig9_verification.png"))
    out.append(F.save_figure(F.fig_capacity(
        [r.summary() for r in study.rows], f"DLCC on {study.robot}",
        PAPER_DLCC_KG if study.robot == PAPER_ROBOT else {}),
        d / "capacity.png"))
    return out


def write_study(study: StudyResult, out: str | Path, *, figures: bool = True, position=None) -> dict[str, list[Path]]:
    """Write ``study`` into ``out`` (see the module docstring); ``position(x) -> (3, N)`` gives
    the platform origin [m] of a path's states for Fig. 4 (:func:`platform_positions`; None:
    ``x[:3]``).

    Returns:
        ``{"summary": [...], "paths": [...], "figures": [...]}``, the files written.
    """
    out = Path(out)
    written: dict[str, list[Path]] = {"summary": [], "paths": [], "figures": []}
    pdir = out / "paths"
    for label, res in study.paths.items():
        written["paths"].append(res.save(pdir, f"path_{_name(label)}_{res.payload:g}kg"))
    for r in study.rows:
        if r.indirect.best is not None:
            written["paths"].append(r.indirect.best.save(pdir, f"dlcc_{_name(r.model)}_{r.boundary}"))
    vp = study.verification_path
    if vp is not None:
        written["paths"].append(vp.save(pdir, f"verification_{_name('K=%g' % study.config.verify_stiffness)}"
                                              f"_{vp.payload:g}kg"))
    if figures:
        written["figures"] = write_figures(study, out / "figures", position=position)
    summary = study.summary()
    summary["files"] = {k: [str(p.relative_to(out)) for p in v] for k, v in written.items()}
    summary["files"]["summary"] = ["summary.json", "table.txt"]  # written next, the manifest last but one
    written["summary"].append(write_json_atomic(out / "summary.json", summary))
    written["summary"].append(write_text_atomic(out / "table.txt", study.table() + "\n"))
    return written

