"""Statics: static tensions, holding torques and equilibrium boundary states.

docs/model.md section 5 (paper Eq. 1 at rest): the static tensions solve
J(X)^T T_s = -G(X). For n = 6 the solution is unique where J is regular. A pose is
rejected when J is singular (condition number above ``max_condition``) or when T_s
has a negative entry (a cable would have to push).

Holding torques: at rest betadd = 0, so tau_s = r T_s for both drive models; for the
flexible drive the spring carries it, K (beta' - beta) = r T_s.
"""

from __future__ import annotations

import numpy as np

from .errors import NegativeTensionError, PoseError, SingularPoseError

#: Condition number of J above which a pose counts as singular.
MAX_CONDITION = 1e8
#: A tension at or below this fraction of |G| counts as slack (a zero tension in floating point).
SLACK_TOLERANCE = 1e-9


def _shown(X) -> str:
    """X for an error message, also when it is not an array (ragged list, object)."""
    try:
        return str(np.asarray(X).tolist())
    except Exception:  # noqa: BLE001 - only for the message
        return repr(X)


def check_pose(X, nx: int) -> np.ndarray:
    """Return X as a float array of shape (nx,), or raise :class:`PoseError`.

    Accepted: nx finite real numbers as a sequence or an array of shape (nx,), (nx, 1)
    or (1, nx). Rejected: other shapes (e.g. (2, 3) for nx = 6), ragged sequences, text
    and non-numeric or complex entries.
    """
    def bad(why: str) -> PoseError:
        return PoseError(f"pose must be {nx} finite numbers [x, y, z, psi, theta, phi] [m, rad]"
                         f"{why}, got {_shown(X)}")

    if isinstance(X, (str, bytes)):
        raise bad(" (not text)")
    try:
        raw = np.asarray(X)
        arr = np.asarray(X, dtype=float)
    except (TypeError, ValueError) as exc:
        raise bad(f" ({exc})") from exc
    if raw.dtype.kind in "USO" and any(isinstance(v, (str, bytes)) for v in raw.ravel()):
        raise bad(" (not text)")
    if arr.shape not in ((nx,), (nx, 1), (1, nx)):
        raise bad(f" as shape ({nx},), ({nx}, 1) or (1, {nx}) (got shape {arr.shape})")
    arr = arr.reshape(nx)
    if not np.all(np.isfinite(arr)):
        raise bad("")
    return arr


def static_tensions(J: np.ndarray, G: np.ndarray, *, X=None, check_sign: bool = True,
                    max_condition: float = MAX_CONDITION) -> np.ndarray:
    """Solve J^T T_s = -G for the static tensions [N].

    Args:
        J: Cable Jacobian at the pose, (n x 6).
        G: Generalized gravity at the pose (6,) [N, N m].
        X: The pose, only for the error messages.
        check_sign: Raise if a tension is negative.
        max_condition: Condition number of J treated as singular.

    Raises:
        SingularPoseError: J is singular or not square.
        NegativeTensionError: A static tension is negative (and ``check_sign``).
    """
    J = np.asarray(J, dtype=float)
    where = "" if X is None else f" at X = {np.round(np.asarray(X, float), 6).tolist()}"
    if J.shape[0] != J.shape[1]:
        raise SingularPoseError(f"static tensions need a square J; got {J.shape}{where}", value=J.shape, name="J")
    cond = np.linalg.cond(J)
    if not np.isfinite(cond) or cond > max_condition:
        raise SingularPoseError(
            f"cable Jacobian is singular{where} (condition number {cond:.3g} > {max_condition:.0e}); "
            "choose a pose away from the singularity (e.g. platform not in the anchor plane)", value=float(cond),
            name="condition number")
    T = np.linalg.solve(J.T, -np.asarray(G, dtype=float))
    if check_sign and np.any(T < 0):
        bad = {int(i): round(float(T[i]), 6) for i in np.flatnonzero(T < 0)}
        raise NegativeTensionError(
            f"static tensions{where} are negative for cables {bad} [N]: the robot cannot hold "
            "this pose with cables that only pull; move the pose inside the static workspace", value=bad,
            name="cables")
    return T


def slack_cables(T: np.ndarray, G: np.ndarray, *, rel_tol: float = SLACK_TOLERANCE) -> dict[int, float]:
    """The cables whose static tension is not strictly positive.

    :func:`static_tensions` rejects only negative tensions, so that a payload at the
    static capacity (where a cable just goes slack) can still be computed. A pose the
    robot must hold at rest (a task's X0, Xf at its nominal payload) needs every
    tension > 0: a slack cable there means the pose is on the border of the static
    workspace and the platform is not held.

    Args:
        T: Static tensions [N].
        G: The generalized gravity they balance; ``rel_tol * |G|`` is the zero threshold.
        rel_tol: Relative threshold below which a tension counts as slack.

    Returns:
        ``{cable index: tension}`` of the slack or negative cables (empty if all pull).
    """
    T = np.asarray(T, dtype=float)
    tol = rel_tol * max(float(np.linalg.norm(G)), 1.0)
    return {int(i): round(float(T[i]), 6) for i in np.flatnonzero(T <= tol)}
