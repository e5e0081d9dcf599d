"""Symbolic rigid-body dynamics D, C, G and frame kinematics from a URDF via Pinocchio.

docs/model.md sections 1-2, paper Eq. 1: D(X) Xdd + C(X, Xd) + G(X) = -J^T T.

Pinocchio's CasADi interface is used to cast the URDF model to ``casadi::SX``. The pip
wheels of ``pin`` ship no ``pinocchio.casadi`` Python module (and cmeel-casadi-kin-dyn,
which has one, pins pin 2.6), so by default a small C++ program
(``pinocchio_bridge.cpp``, with ``pinocchio_bridge_dynamics.cpp`` compiled beside it in
parallel) is compiled once per environment against the wheels' headers and run once per URDF; it saves a serialized ``casadi.Function``. Where ``pinocchio.casadi`` imports (conda installs), it is used
instead and no compiler is needed.

Both artefacts (the bridge executable and the per-URDF Function ``models/<stem>-<hash>.casadi``)
live in the cache of :mod:`cable_robot.codegen.compiler`, are written atomically with a
sha256 sidecar, and are verified when used (:mod:`cable_robot.codegen.artefacts`). The
bridge runs in a child process of its own session (killed with its group on Ctrl-C). Its
exit status tells who is at fault: 3 (its own model error message) blames the URDF
(:class:`RobotDescriptionError`); anything else (a crash, a loader error, an executable
that does not start, no or an unloadable output) blames the bridge, which is moved aside,
rebuilt once and run again. A corrupt cached model is moved aside and made anew.
"""

from __future__ import annotations

import hashlib
import re
import subprocess
import sysconfig
import tempfile
import warnings
from pathlib import Path
from typing import Callable, Sequence

import casadi as ca

from ..errors import BuildError, RobotDescriptionError
from .artefacts import fallback_cache, install, notice, quarantine, sha256_file, verify, writable_root
from .children import describe_exit, one_line, run_child
from .compiler import BuildSpec, cache_dir, compile_cached

BRIDGE_SOURCE = Path(__file__).with_name("pinocchio_bridge.cpp")
#: The bridge's other translation unit and their shared header (compiled in parallel).
BRIDGE_SOURCES = (BRIDGE_SOURCE, Path(__file__).with_name("pinocchio_bridge_dynamics.cpp"))
BRIDGE_HEADER = Path(__file__).with_name("pinocchio_bridge.hpp")

_BRIDGE_DEFINES = (
    "BOOST_MPL_LIMIT_LIST_SIZE=30",
    "BOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "BOOST_FUSION_INVOKE_MAX_ARITY=12",
    "PINOCCHIO_WITH_URDFDOM",
    "PINOCCHIO_URDFDOM_HEADERS_MAJOR_VERSION=3",
    "PINOCCHIO_URDFDOM_HEADERS_MINOR_VERSION=0",
    "PINOCCHIO_URDFDOM_HEADERS_PATCH_VERSION=0",
)


def _site_dirs() -> list[Path]:
    paths = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    import casadi  # noqa: F401  (locate the wheel that is actually imported)
    paths.add(str(Path(ca.__file__).resolve().parent.parent))
    return [Path(p) for p in paths]


def _find_dir(rel: str) -> Path:
    for site in _site_dirs():
        cand = site / rel
        if cand.exists():
            return cand
    raise BuildError(
        f"Cannot find '{rel}' in site-packages ({[str(s) for s in _site_dirs()]}). "
        "Install the runtime dependencies: `pip install pin casadi cmeel-urdfdom-headers`."
    )


def bridge_spec() -> BuildSpec:
    """The build specification of the Pinocchio-CasADi bridge executable."""
    cmeel = _find_dir("cmeel.prefix")
    casadi_dir = Path(ca.__file__).resolve().parent
    headers = cmeel / "include" / "urdfdom_headers"
    if not (headers / "urdf_model").exists():
        raise BuildError(
            f"urdfdom headers not found under {headers}. Install them: `pip install cmeel-urdfdom-headers`."
        )
    return BuildSpec(
        name="pinocchio_bridge",
        sources=BRIDGE_SOURCES,
        headers=(BRIDGE_HEADER,),
        kind="executable",
        language="c++",
        include_dirs=(cmeel / "include", casadi_dir / "include",
                      casadi_dir / "include" / "eigen3", headers),
        library_dirs=(cmeel / "lib", casadi_dir),
        libraries=("pinocchio_parsers", "pinocchio_default", "casadi"),
        defines=_BRIDGE_DEFINES,
        flags=("-O1", "-w"),
    )


def _have_pinocchio_casadi() -> bool:
    try:
        import pinocchio.casadi  # noqa: F401
    except ImportError:
        return False
    return True


def _function_via_pinocchio_casadi(urdf: Path, base: str, payload: str, frames: Sequence[str]) -> ca.Function:
    """Same Function as the C++ bridge, through the ``pinocchio.casadi`` Python module."""
    import numpy as np
    import pinocchio as pin
    import pinocchio.casadi as cpin

    model = pin.buildModelFromUrdf(str(urdf))
    cmodel = cpin.Model(model)
    m_p = ca.SX.sym("m_p")
    inertia = ca.SX.sym("inertia", 10)
    offset = ca.SX.sym("payload_offset", 3)
    pf = model.frames[model.getFrameId(payload)]
    i = inertia
    Ic = ca.vertcat(ca.horzcat(i[4], i[5], i[7]), ca.horzcat(i[5], i[6], i[8]), ca.horzcat(i[7], i[8], i[9]))
    cmodel.inertias[pf.parentJoint] = cpin.Inertia(i[0], i[1:4], Ic)  # as the C++ bridge
    cmodel.inertias[pf.parentJoint] += cpin.Inertia(m_p, offset, ca.SX(np.zeros((3, 3))))
    cdata = cmodel.createData()
    q = ca.SX.sym("q", model.nq)
    v = ca.SX.sym("v", model.nv)
    D = cpin.crba(cmodel, cdata, q)
    D = ca.triu(D) + ca.triu(D, False).T
    nle = cpin.nonLinearEffects(cmodel, cdata, q, v)
    G = cpin.computeGeneralizedGravity(cmodel, cdata, q)
    cpin.framesForwardKinematics(cmodel, cdata, q)
    base_inv = cdata.oMf[model.getFrameId(base)].inverse()
    P, Rs = [], []
    for name in frames:
        bMf = base_inv * cdata.oMf[model.getFrameId(name)]
        P.append(bMf.translation)
        Rs.append(bMf.rotation)
    return ca.Function("pinocchio_dynamics", [q, v, m_p, inertia, offset],
                       [D, nle, G, ca.horzcat(*P), ca.horzcat(*Rs)], ["q", "v", "m_p", "inertia", "payload_offset"],
                       ["D", "nle", "G", "frame_positions", "frame_rotations"])


def body_parameters(urdf: Path, payload_frame: str) -> tuple:
    """The numbers the bridge Function takes as inputs: the platform body's inertia and the
    payload offset, from numeric Pinocchio.

    Returns:
        ``(inertia[10], payload_offset[3])``: (m [kg], c [m] (3), Ixx, Ixy, Iyy, Ixz, Iyz,
        Izz [kg m^2] about c) of the body that carries ``payload_frame``, in its joint frame
        (fixed children merged, as Pinocchio builds it), and the payload frame's position
        in that frame [m].
    """
    import numpy as np
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(urdf))
    pf = model.frames[model.getFrameId(payload_frame)]
    body = model.inertias[pf.parentJoint]
    M = np.asarray(body.inertia)
    inertia = np.array([body.mass, *np.asarray(body.lever), M[0, 0], M[0, 1], M[1, 1], M[0, 2], M[1, 2], M[2, 2]])
    return inertia, np.array(pf.placement.translation, dtype=float)


def specialise(pin_param: ca.Function, inertia, payload_offset) -> ca.Function:
    """``pinocchio_dynamics(q, v, m_p)``: the bridge Function with one robot's body numbers bound."""
    nq, nv = pin_param.size1_in(0), pin_param.size1_in(1)
    q, v, m_p = ca.SX.sym("q", nq), ca.SX.sym("v", nv), ca.SX.sym("m_p")
    out = pin_param(q=q, v=v, m_p=m_p, inertia=ca.DM(inertia), payload_offset=ca.DM(payload_offset))
    names = ["D", "nle", "G", "frame_positions", "frame_rotations"]
    return ca.Function("pinocchio_dynamics", [q, v, m_p], [out[k] for k in names], ["q", "v", "m_p"], names)


def pinocchio_function(
    urdf: Path,
    base_frame: str,
    payload_frame: str,
    frames: Sequence[str],
    *,
    cache: Path | None = None,
    progress: Callable[[str], None] | None = None,
) -> ca.Function:
    """Return the symbolic Pinocchio model of a URDF as one CasADi Function.

    The Function ``pinocchio_dynamics(q[nq], v[nv], m_p, inertia[10], payload_offset[3]) ->
    (D, nle, G, frame_positions[3 x nf], frame_rotations[3 x 3nf])`` gives the joint-space
    inertia D(q; m_p) [kg, kg m, kg m^2], the nonlinear effects C(q, v) + G(q) [N, N m],
    the generalized gravity G(q) and the placement of each frame in ``frames`` relative to
    ``base_frame``. The payload is a point mass m_p [kg] at ``payload_offset`` [m] in the
    body that carries ``payload_frame``, whose own inertia is the ``inertia`` input
    (:func:`body_parameters` gives both for this URDF; :func:`specialise` binds them).

    Args:
        urdf: Path of the URDF file.
        base_frame: Frame the positions are expressed in (``base``).
        payload_frame: Frame where the point payload sits.
        frames: Frames whose placements are returned, in order.
        cache: Cache directory (default :func:`cable_robot.codegen.compiler.cache_dir`).
        progress: Message sink for slow steps (default: stderr).

    Raises:
        RobotDescriptionError: Pinocchio rejects the URDF or a frame name (bridge exit 3).
        BuildError: The bridge could not be compiled, or fails even when rebuilt.
        CompilerNotFoundError: No C++ compiler, no ``pinocchio.casadi`` and no cached bridge.
    """
    urdf = Path(urdf)
    with tempfile.TemporaryDirectory(prefix="cable_robot-urdf-") as tmp:
        placed = _placed_at_origin(urdf, base_frame, Path(tmp))
        return _pinocchio_function(placed or urdf, urdf, base_frame, payload_frame, frames, cache=cache,
                                   progress=progress)


#: The world -> base placement every model is built with: z down, gravity +z of the base.
BASE_ORIGIN = {"xyz": "0 0 0", "rpy": "3.141592653589793 0 0"}


def _placed_at_origin(urdf: Path, base_frame: str, directory: Path) -> Path | None:
    """A copy of ``urdf`` whose world -> base joint has :data:`BASE_ORIGIN`, or None (no
    such joint straight from the root, or the file cannot be parsed: the bridge reports it).

    Every quantity of the model is in the base frame (D, C, G in base coordinates, frame
    placements relative to the base), so where the base sits in the world changes none of
    them, as long as gravity is +z of the base, which :func:`cable_robot.urdf_model.load_urdf`
    checked. Building every model with one base placement makes a robot moved as a whole
    share the model and the compiled code of the unmoved one (no compile).
    """
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(urdf).getroot()
    except (ET.ParseError, OSError):
        return None
    joints = {j.find("child").get("link"): j for j in root.findall("joint") if j.find("child") is not None}
    joint = joints.get(base_frame)
    parent = joint.find("parent") if joint is not None else None
    if joint is None or joint.get("type") != "fixed" or parent is None or parent.get("link") in joints:
        return None
    origin = joint.find("origin")
    if origin is None:
        origin = ET.SubElement(joint, "origin")
    origin.attrib.update(BASE_ORIGIN)
    placed = directory / urdf.name
    placed.write_text(ET.tostring(root, encoding="unicode"))
    return placed


def _pinocchio_function(urdf: Path, source: Path, base_frame: str, payload_frame: str, frames: Sequence[str], *,
                        cache: Path | None, progress) -> ca.Function:
    """:func:`pinocchio_function` of the URDF the bridge reads (``source``: the user's file, for messages)."""
    if _have_pinocchio_casadi():
        try:
            return _function_via_pinocchio_casadi(urdf, base_frame, payload_frame, frames)
        except Exception as exc:  # pragma: no cover - depends on the install
            warnings.warn(f"pinocchio.casadi failed ({exc}); falling back to the compiled bridge")
    cache = Path(cache) if cache is not None else cache_dir()
    spec = bridge_spec()

    def bridge(root: Path | None = None) -> Path:
        return compile_cached(spec, cache=root or cache, progress=progress, check=bridge_check)

    exe = bridge()
    h = hashlib.sha256()
    h.update(urdf.read_bytes())
    h.update("\0".join([exe.name, base_frame, payload_frame, *frames]).encode())
    rel = Path("models") / f"{urdf.stem}-{h.hexdigest()[:16]}.casadi"
    args = [str(urdf), base_frame, payload_frame, *frames]
    fun, reason = _cached_model(cache / rel)
    if fun is not None:
        return fun
    root = writable_root(cache, "models")
    report = None
    if root != cache:
        if reason:
            report = f"cached model {rel} in {cache} is corrupt ({reason}); the cache is not writable, so it was "\
                     f"made anew in {root}"
        fun, reason2 = _cached_model(root / rel)
        if fun is not None:
            if report:
                notice(f"cable-robot: {report.replace('made anew in', 'taken from')}")
            return fun
        reason = reason2
    if reason:
        try:
            moved = quarantine(root / rel, recheck=not reason.startswith("load failed"))
        except OSError as exc:
            raise BuildError(f"Cannot move the corrupt {root / rel} aside ({one_line(exc)}). Delete it by hand.",
                             value=str(root / rel)) from exc
        report = report or f"cached model {rel} was corrupt ({reason}); moved to " \
                           f"{moved.name if moved else '(gone)'} and made anew"
    fun = _run_bridge(bridge, exe, args, root / rel, urdf, source)
    if report:
        notice(f"cable-robot: {report}")
    return fun


def bridge_check(exe: Path) -> str | None:
    """Smoke test of a fresh bridge: run without arguments, it must print its usage and exit 2."""
    try:
        proc = run_child([str(exe)], timeout=120)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"does not run: {one_line(exc)}"
    if proc.returncode == 2 and "usage" in proc.stderr:
        return None
    return describe_exit(proc)


def _cached_model(target: Path) -> tuple[ca.Function | None, str | None]:
    """(Function, None) if ``target`` is intact and loads, (None, reason) if corrupt, (None, None) if missing."""
    if not target.exists():
        return None, None
    reason = verify(target)
    if reason is not None:
        return None, reason
    try:
        return ca.Function.load(str(target)), None
    except Exception as exc:  # noqa: BLE001 - any load failure counts as corruption
        return None, f"load failed: {one_line(exc)}"


def _model_error(text: str) -> str:
    """The bridge's report of a model error in one line: urdfdom's ``Error: ...`` lines
    without their source locations (``at line 612 in .../joint.cpp``), joined by "; "."""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    said = [re.sub(r"^Error:\s*", "", ln) for ln in lines if not re.match(r"at line \d+ in ", ln)]
    return "; ".join(dict.fromkeys(said)) or "no reason given"


def _run_bridge(bridge, exe: Path, args: list[str], target: Path, urdf: Path, source: Path) -> ca.Function:
    """Run the bridge on ``urdf`` to make ``target``; heal the bridge once if it, not the URDF
    (``source``: the user's file, which messages name), fails."""
    for attempt in (0, 1):
        with tempfile.TemporaryDirectory(prefix="cable_robot-model-") as tmp:
            out = Path(tmp) / target.name
            why = None
            try:
                proc = run_child([str(exe), args[0], str(out), *args[1:]])
            except OSError as exc:
                why = f"does not run: {one_line(exc)}"
            else:
                if proc.returncode == 3:  # the bridge's own report of a model error
                    said = _model_error(proc.stderr or proc.stdout).replace(str(urdf), str(source))
                    raise RobotDescriptionError(f"Pinocchio could not build a model from {source}: {said}",
                                                value=str(source), name="urdf")
                if proc.returncode != 0:
                    why = describe_exit(proc)
                elif not out.is_file():
                    why = "it wrote no model"
                else:
                    try:
                        fun = ca.Function.load(str(out))
                    except Exception as exc:  # noqa: BLE001
                        why = f"it wrote an unloadable model: {one_line(exc)}"
            if why is None:
                try:
                    install(out, target, inputs={"urdf": str(source), "urdf_sha256": sha256_file(urdf),
                                                 "bridge": exe.name, "bridge_sha256": sha256_file(exe),
                                                 "arguments": args[1:]})
                except OSError as exc:
                    notice(f"cable-robot: warning: cannot cache the model {target} ({one_line(exc)})")
                return fun
        if attempt:
            break
        old = exe
        try:
            moved, root = quarantine(exe, recheck=False), None
        except OSError:  # read-only cache: build the bridge in the temporary cache
            moved, root = None, fallback_cache()
        exe = bridge(root)
        notice(f"cable-robot: cached {old.name} was corrupt ({why}); "
               + (f"moved to {moved.name} and rebuilt" if moved else f"rebuilt in {exe.parent}"))
    raise BuildError(f"The rebuilt Pinocchio bridge {exe} fails too ({why}). Its libraries (pin, casadi, "
                     "cmeel-urdfdom-headers) or the compiler are broken: reinstall them "
                     "(`pip install --force-reinstall pin casadi`) and run again.", value=str(exe))
