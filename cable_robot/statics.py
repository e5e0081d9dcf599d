"""Statics: static tensions, holding torques and equilibrium boundary states.

docs/model.md section 5 (paper Eq. 1 at rest): the static tensions solve
J(X)^T T_s = -G(X), with J the n x k cable Jacobian. For n = k the solution is unique
where J is regular. For n > k (a redundant robot) it is not: :func:`static_tensions`
returns the distribution of least holding effort |r T_s|^2 within the tension bounds,
a small quadratic programme (:func:`distribution`), and :func:`static_capacity_lp`
the largest payload for which any admissible distribution exists (a linear programme).
A pose is rejected when J is singular (condition number above ``max_condition``) or
when T_s has a negative entry (a cable would have to push).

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
        coords = "[x, y, z, psi, theta, phi] [m, rad]" if nx == 6 else "(one per chain joint) [m or rad]"
        return PoseError(f"pose must be {nx} finite numbers {coords}{why}, got {_shown(X)}")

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
                    max_condition: float = MAX_CONDITION, weights=None, lower=None,
                    upper=None) -> np.ndarray:
    """The static tensions T_s with J^T T_s = -G [N].

    For n = k, the unique solution. For n > k, :func:`distribution`: the least holding
    effort |weights * T_s|^2 within [lower, upper], or without bounds (the minimum-norm
    solution) when none is admissible and ``check_sign`` is False.

    Args:
        J: Cable Jacobian at the pose, (n x k), n >= k.
        G: Generalized gravity at the pose (k,) [N, N m].
        X: The pose, only for the error messages.
        check_sign: Raise if a tension is negative (n > k: if no distribution within the
            bounds exists).
        max_condition: Condition number of J treated as singular.
        weights: n > k: the pulley radii r [m] (holding torques r T_s); default 1.
        lower: n > k: the least tension of each cable [N]; default 0.
        upper: n > k: the largest [N]; default none.

    Raises:
        SingularPoseError: J is singular (rank below k) or has fewer rows than columns.
        NegativeTensionError: A static tension is negative (and ``check_sign``).
    """
    J = np.asarray(J, dtype=float)
    where = "" if X is None else f" at X = {np.round(np.asarray(X, float), 6).tolist()}"
    if J.ndim != 2 or J.shape[0] < J.shape[1]:
        raise SingularPoseError(f"static tensions need n >= k, a J of n cables x k coordinates; got {J.shape}"
                                f"{where}", value=J.shape, name="J")
    cond = np.linalg.cond(J)
    if not np.isfinite(cond) or cond > max_condition:
        raise SingularPoseError(
            f"cable Jacobian is singular{where} (condition number {cond:.3g} > {max_condition:.0e}); "
            "choose a pose away from the singularity (e.g. platform not in the anchor plane)", value=float(cond),
            name="condition number")
    if J.shape[0] > J.shape[1]:
        n = J.shape[0]
        lo = np.zeros(n) if lower is None else np.broadcast_to(np.asarray(lower, float), (n,))
        hi = np.full(n, np.inf) if upper is None else np.broadcast_to(np.asarray(upper, float), (n,))
        T = distribution(J, G, weights=weights, lower=lo, upper=hi)
        if T is None:
            T = minimum_norm(J, G, weights)
            if check_sign:
                raise NegativeTensionError(
                    f"no static tensions{where} within the cable bounds [{lo.min():g}, {hi.max():g}] N balance "
                    f"gravity (the least-effort ones are {np.round(T, 3).tolist()} N): the robot cannot hold this "
                    "pose with cables that only pull, within their bounds; move the pose inside the static "
                    "workspace or widen [drives] min_tension / max_tension", value=T.tolist(),
                    name="cables")
        return T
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


def minimum_norm(J: np.ndarray, G: np.ndarray, weights=None) -> np.ndarray:
    """The T minimising |w T|^2 subject to J^T T = -G [N] (no bounds): T = W^-2 J (J^T W^-2 J)^-1 (-G)."""
    J = np.asarray(J, float)
    w2 = np.ones(J.shape[0]) if weights is None else np.asarray(weights, float) ** 2
    Jw = J / w2[:, None]
    return Jw @ np.linalg.solve(J.T @ Jw, -np.asarray(G, float))


#: Iterations of the active-set QP of :func:`distribution`, per cable.
_QP_ITERATIONS = 10


def distribution(J: np.ndarray, G: np.ndarray, *, weights=None, lower, upper) -> np.ndarray | None:
    """The tensions of least holding effort: min |w T|^2 s.t. J^T T = -G, lower <= T <= upper [N].

    A primal active-set method on the bounds (Nocedal and Wright, Algorithm 16.3), exact
    to rounding. It starts from the unbounded minimum-norm solution if that is
    admissible (then it is the answer), else from a feasible point of the linear
    programme of :func:`scipy.optimize.linprog`.

    Args:
        J: Cable Jacobian (n x k), n > k.
        G: Generalized gravity (k,) [N, N m].
        weights: Per-cable weights w (the pulley radii, so that w T are holding torques).
        lower, upper: Tension bounds (n,) [N]; upper may be inf.

    Returns:
        The tensions (n,), or None when no T within the bounds balances G.
    """
    from scipy.optimize import linprog

    J, G = np.asarray(J, float), np.asarray(G, float)
    n, k = J.shape
    w2 = np.ones(n) if weights is None else np.asarray(weights, float) ** 2
    lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    scale = max(float(np.linalg.norm(G)), 1.0)
    tol = 1e-10 * scale
    T = minimum_norm(J, G, weights)
    if np.all(T >= lo - tol) and np.all(T <= hi + tol):
        return T
    lp = linprog(np.zeros(n), A_eq=J.T, b_eq=-G, bounds=list(zip(lo, np.where(np.isfinite(hi), hi, None))),
                 method="highs")
    if lp.status != 0:
        return None
    T = np.clip(lp.x, lo, hi)
    work = {i: ("lo" if abs(T[i] - lo[i]) <= tol else "hi") for i in range(n)
            if abs(T[i] - lo[i]) <= tol or abs(T[i] - hi[i]) <= tol}
    for _ in range(_QP_ITERATIONS * n):
        free = np.array([i for i in range(n) if i not in work], dtype=int)
        p = np.zeros(n)
        if free.size:  # min 1/2 (T + p)^T H (T + p) with p = 0 on the working set and J^T p = 0
            A = J[free].T
            kkt = np.block([[np.diag(w2[free]), A.T], [A, np.zeros((k, k))]])
            rhs = np.r_[-w2[free] * T[free], np.zeros(k)]
            p[free] = np.linalg.lstsq(kkt, rhs, rcond=None)[0][:free.size]
        if np.max(np.abs(p)) <= tol:
            rows = free if free.size else np.arange(n)
            nu = np.linalg.lstsq(J[rows], (w2 * T)[rows], rcond=None)[0]
            mu = w2 * T - J @ nu  # the bound multipliers: >= 0 at a lower bound, <= 0 at an upper one
            wrong = {i: (mu[i] if work[i] == "lo" else -mu[i]) for i in work}
            worst = min(wrong, key=wrong.get, default=None)
            if worst is None or wrong[worst] >= -tol:
                return T
            del work[worst]
            continue
        alpha, block = 1.0, None
        for i in free:
            if p[i] < 0 and np.isfinite(lo[i]):
                a = (lo[i] - T[i]) / p[i]
                if a < alpha:
                    alpha, block = a, (i, "lo")
            elif p[i] > 0 and np.isfinite(hi[i]):
                a = (hi[i] - T[i]) / p[i]
                if a < alpha:
                    alpha, block = a, (i, "hi")
        T = T + max(alpha, 0.0) * p
        if block is not None:
            work[block[0]] = block[1]
            T[block[0]] = lo[block[0]] if block[1] == "lo" else hi[block[0]]
    return T


def static_capacity_lp(J: np.ndarray, G0: np.ndarray, G1: np.ndarray, tension_cap: np.ndarray) -> float:
    """The largest payload m >= 0 held at one pose by some tensions 0 <= T <= tension_cap [kg].

    The linear programme max m s.t. J^T T = -(G0 + m G1) over (T, m), with G(X; m) = G0 + m G1
    affine in the payload (:func:`scipy.optimize.linprog`, HiGHS).

    Args:
        J: Cable Jacobian (n x k).
        G0: Generalized gravity of the empty platform (k,) [N, N m].
        G1: Its increase per kg of payload (k,) [N/kg].
        tension_cap: The largest tension of each cable, tau_s / r [N].

    Returns:
        The capacity [kg]; ``inf`` if unbounded, 0 if not even the empty platform is held.
    """
    from scipy.optimize import linprog

    J = np.asarray(J, float)
    n = J.shape[0]
    c = np.r_[np.zeros(n), -1.0]
    A_eq = np.hstack([J.T, np.asarray(G1, float)[:, None]])
    bounds = [(0.0, float(u)) for u in tension_cap] + [(0.0, None)]
    lp = linprog(c, A_eq=A_eq, b_eq=-np.asarray(G0, float), bounds=bounds, method="highs")
    if lp.status == 3:
        return float("inf")
    if lp.status != 0:
        return 0.0
    return float(lp.x[-1])
