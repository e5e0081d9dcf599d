"""``cable-robot info``: the robot's cables, masses, and the static tensions and holding
torques at the task's end poses (docs/model.md sections 5, 7)."""

from __future__ import annotations

from ..atomic import dumps
from . import exitcodes
from .command_support import progress


def info_data(robot, payload: float) -> dict:
    """Everything ``cable-robot info`` reports, as a dict of plain numbers, lists and strings
    (an unbounded ``max_tension`` is ``inf``; :func:`cable_robot.atomic.dumps` writes it as
    null in strict JSON)."""
    task = robot.task
    r = robot.drives.array("pulley_radius")
    tau_s = robot.drives.array("stall_torque")
    a = robot.structure.base_anchor_positions
    c = robot.structure.platform_anchor_positions
    ends = {}
    for label, X in (("x0", task.x0), ("xf", task.xf)):
        T = robot.static_tensions(X, payload)
        ends[label] = {"pose": list(X), "cable_lengths_m": robot.cable_lengths(X).tolist(),
                       "static_tensions_N": T.tolist(), "holding_torques_Nm": (r * T).tolist(),
                       "torque_over_stall": (r * T / tau_s).tolist()}
    return {
        "robot": robot.name,
        "urdf": str(robot.config.urdf),
        "n_cables": robot.n,
        "platform_mass_kg": robot.structure.platform_mass,
        "payload_kg": payload,
        "task": {"x0": list(task.x0), "xf": list(task.xf), "tf_s": task.tf},
        "cables": [{"index": i, "base_anchor_m": a[i].tolist(), "platform_anchor_m": c[i].tolist(),
                    "pulley_radius_m": float(r[i]), "stall_torque_Nm": float(tau_s[i])}
                   for i in range(robot.n)],
        "drives": {f: list(getattr(robot.drives, f)) for f in robot.drives.FIELDS + robot.drives.OPTIONAL},
        "ends": ends,
    }


def _print_info(d: dict) -> None:
    print(f"robot {d['robot']}  ({d['urdf']})")
    print(f"  cables {d['n_cables']}, platform mass {d['platform_mass_kg']:.3f} kg, "
          f"payload {d['payload_kg']:.3f} kg, total {d['platform_mass_kg'] + d['payload_kg']:.3f} kg")
    t = d["task"]
    print(f"  task  X0 = {t['x0']}  ->  Xf = {t['xf']}  in {t['tf_s']} s")
    print("  cable  base anchor [m]              platform anchor [m]          r [m]  tau_s [N m]")
    for cab in d["cables"]:
        fa = " ".join(f"{v:7.3f}" for v in cab["base_anchor_m"])
        fc = " ".join(f"{v:7.3f}" for v in cab["platform_anchor_m"])
        print(f"  {cab['index']:>5}  {fa}      {fc}      {cab['pulley_radius_m']:.3f}  {cab['stall_torque_Nm']:.3f}")
    for label, e in d["ends"].items():
        print(f"  at {label} = {e['pose']}:")
        print("  cable  length [m]  T_s [N]  holding torque [N m]  torque/stall")
        for i in range(d["n_cables"]):
            print(f"  {i:>5}  {e['cable_lengths_m'][i]:10.4f}  {e['static_tensions_N'][i]:7.2f}"
                  f"  {e['holding_torques_Nm'][i]:20.4f}  {e['torque_over_stall'][i]:12.3f}")


def cmd_info(args) -> int:
    from ..codegen.loader import load_robot

    robot = load_robot(args.robot, progress=progress(args.quiet))
    payload = robot.task.payload if args.payload is None else args.payload
    d = info_data(robot, payload)
    if args.json:
        print(dumps(d))
    else:
        _print_info(d)
    return exitcodes.OK
