"""Range-checked ``type=`` converters of the ``cable-robot`` options.

Every numeric option is checked when it is parsed, before any robot is built: a bad
value ends the command at once with one line naming the option, the value and the valid
range (``cable-robot dlcc: error: argument --tol: must be a finite number > 0 [kg], got
'0'``) and exit status 2.

The direct method's grid has a resolution floor: the bundled robot's motor mode is
about 158 rad/s (a period of 0.04 s) over tf = 1 s, so fewer than
:data:`COARSE_INTERVALS` intervals do not resolve it and the DLCC they give is too high
(``--intervals 1`` reports 20.7 kg); fewer than :data:`MIN_INTERVALS` are refused.
"""

from __future__ import annotations

import argparse
import math
from typing import Callable

from ..errors import ParameterError

#: Fewest collocation intervals of the direct method that are accepted.
MIN_INTERVALS = 4
#: Below this many intervals the direct DLCC is under-resolved (a warning).
COARSE_INTERVALS = 20
#: The default grid of the direct method.
DEFAULT_INTERVALS = 40


def _number(text: str, kind: type, rule: str):
    try:
        value = kind(text)
    except (TypeError, ValueError):
        raise argparse.ArgumentTypeError(f"must be {rule}, got {text!r}") from None
    if kind is float and not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be {rule}, got {text!r}")
    return value


def float_above(low: float, unit: str = "", *, inclusive: bool = False) -> Callable[[str], float]:
    """A converter to a finite float ``> low`` (``>= low`` if ``inclusive``).

    Args:
        low: The bound.
        unit: Unit shown in the message, e.g. ``"[kg]"``.
        inclusive: Accept ``low`` itself.

    Returns:
        The ``type=`` callable; it raises :class:`argparse.ArgumentTypeError`.
    """
    rule = f"a finite number {'>=' if inclusive else '>'} {low:g}" + (f" {unit}" if unit else "")

    def convert(text: str) -> float:
        value = _number(text, float, rule)
        if not (value >= low if inclusive else value > low):
            raise argparse.ArgumentTypeError(f"must be {rule}, got {text!r}")
        return value

    convert.__name__ = "number"
    return convert


def positive_float(unit: str = "") -> Callable[[str], float]:
    """A converter to a finite float > 0 (see :func:`float_above`)."""
    return float_above(0.0, unit)


def nonneg_float(unit: str = "") -> Callable[[str], float]:
    """A converter to a finite float >= 0 (see :func:`float_above`)."""
    return float_above(0.0, unit, inclusive=True)


def int_at_least(k: int, what: str = "") -> Callable[[str], int]:
    """A converter to an int ``>= k``.

    Args:
        k: The smallest accepted value.
        what: What the number counts, shown in the message, e.g. ``"nodes"``.

    Returns:
        The ``type=`` callable; it raises :class:`argparse.ArgumentTypeError`.
    """
    rule = f"an integer >= {k}" + (f" ({what})" if what else "")

    def convert(text: str) -> int:
        value = _number(text, int, rule)
        if value < k:
            raise argparse.ArgumentTypeError(f"must be {rule}, got {text!r}")
        return value

    convert.__name__ = "integer"
    return convert


#: ``--intervals``: the direct method's grid, at least :data:`MIN_INTERVALS`.
intervals = int_at_least(MIN_INTERVALS, f"collocation intervals; {DEFAULT_INTERVALS} is the default, "
                                        f"fewer than {COARSE_INTERVALS} under-resolve the DLCC")


def port(text: str) -> int:
    """``--port``: a TCP port, 1-65535."""
    value = _number(text, int, "a TCP port 1-65535")
    if not 1 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"must be a TCP port 1-65535, got {text!r}")
    return value


def resolution_warnings(n: int) -> list[str]:
    """Warnings about a direct-method grid of ``n`` intervals (none if it is fine)."""
    if n >= COARSE_INTERVALS:
        return []
    return [f"--intervals {n} under-resolves the direct DLCC (the motor mode, about 158 rad/s over tf = 1 s, "
            f"needs at least {COARSE_INTERVALS} intervals; it comes out too high): use --intervals "
            f"{DEFAULT_INTERVALS} (the default) or more"]


def check_dlcc_options(args: argparse.Namespace) -> bool:
    """Refuse ``cable-robot dlcc`` options that the chosen method does not take, and say
    whether the command solves the direct max-payload NLP.

    The bisection starts next to the direct DLCC by default (``--from-direct`` says so
    explicitly); ``--climb`` makes it climb from ``--m0`` in ``--step`` increments without
    the NLP, as ``--method increment`` (the paper's algorithm) always does.

    Returns:
        True if the direct NLP runs: ``--method direct``, or ``bisect`` without ``--climb``.

    Raises:
        ParameterError: ``--climb`` with ``--from-direct`` or without bisection,
            ``--from-direct`` without bisection, ``--refine`` without the direct NLP, or a
            payload-search option (``--m0``, ``--step``, ``--tol``) with ``--method direct``,
            which maximises the payload in one NLP.
    """
    climb = args.climb
    if climb and args.method != "bisect":
        raise ParameterError(f"--climb is how the bisection starts without the direct NLP; it needs --method bisect, "
                             f"got --method {args.method}", value=args.method, name="climb")
    if climb and args.from_direct:
        raise ParameterError("--climb and --from-direct are the two ways the bisection starts: give one of them "
                             "(the default is --from-direct)", value="--climb --from-direct", name="climb")
    if args.from_direct and args.method != "bisect":
        raise ParameterError(f"--from-direct starts the bisection next to the direct DLCC; it needs --method bisect, "
                             f"got --method {args.method}", value=args.method, name="from_direct")
    uses_direct = args.method == "direct" or (args.method == "bisect" and not climb)
    if args.refine and not uses_direct:
        how = "--climb skips it" if climb else f"--method {args.method} solves none"
        raise ParameterError(f"--refine refines the direct method's grid; {how}: use --method direct or bisect "
                             "without --climb", value=args.method, name="refine")
    search = [f"--{name}" for name in ("m0", "step", "tol") if getattr(args, name) is not None]
    if args.method == "direct" and search:
        raise ParameterError(f"{' '.join(search)}: options of the TPBVP payload search; --method direct maximises the "
                             f"payload in one NLP and takes none of them (its accuracy: --intervals, --refine)",
                             value=search, name="method")
    return uses_direct
