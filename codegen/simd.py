"""Generated C that evaluates a Function at four mesh nodes at once: SIMD across nodes.

The collocation solver evaluates the Hamiltonian right-hand side and its Jacobian at every
node and midpoint of a mesh, thousands of times per payload search, with the same
straight-line code at every node. CasADi generates that code for one node on ``double``
scalars. :func:`vectorized_source` rewrites it for four nodes on GCC vector types (``v4``,
four doubles, one AVX register): every scalar operation becomes the same operation on four
lanes, so each lane computes exactly what the scalar code computes at its node, bit for
bit (IEEE arithmetic is per lane, contraction is off, and the library calls, ``sin``,
``cos``, ``sqrt``, ``fmax`` and the rest, are made lane by lane to the same libm). On the
flexible Hamiltonian (one AMD EPYC core) the Jacobian took 22.6 us per node against 97 us,
the right-hand side 0.96 us against 2.9-3.1 us.

The rewrite knows the statements CasADi emits for SX Functions (``aN=...;`` assignments
of arithmetic, comparisons, ``if_else``, constants, input reads and output writes, and
calls of the functions in :data:`UNARY` and :data:`BINARY`); any other statement raises
:class:`UnsupportedCode`, and the caller keeps the scalar library (a drive model with an
operation not listed here still runs, at the scalar speed).

Each Function ``f`` of one dense input per node (and optionally one dense input shared by
all nodes, the parameters) and one output becomes an exported

.. code-block:: c

    void f_nodes(long m, const double *y, const double *p, double *out, const long *pos, long stride);

which evaluates ``f`` at the m nodes ``y`` ((m, n_in) row-major) with the parameters
``p``, and writes nonzero k of node i to ``out[i * stride + pos[k]]`` (so ``out``, zeroed
by the caller, receives each node's dense output at its positions). A partial last group
of four repeats its last node. :class:`NodeKernel` calls it from NumPy.
"""

from __future__ import annotations

import ctypes
import dataclasses
import re
from pathlib import Path

import casadi as ca
import numpy as np

from ..errors import BuildError, ParameterError

#: Lanes of the vector type.
LANES = 4

#: Library functions of one argument the scalar code may call, made lane by lane.
UNARY = ("sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh", "exp", "log", "sqrt", "fabs",
         "floor", "ceil", "erf", "log1p", "expm1")
#: Library functions of two arguments, made lane by lane (CasADi's helpers ``casadi_fmax``,
#: ``casadi_fmin`` and ``casadi_fabs`` are C99's ``fmax``, ``fmin`` and ``fabs``, and ``casadi_sign``
#: is ``sign1`` of :data:`SIMD_PRELUDE`).
BINARY = ("fmax", "fmin", "pow", "atan2", "fmod", "copysign", "hypot")

#: Everything the vectorised code needs before the rewritten functions. The pragma turns on
#: GCC's "expensive optimizations" at every level, for the one thing in them this code needs:
#: the pass that puts ``vzeroupper`` before a call (GCC runs it only with them, that is from
#: -O2 on). Without it, -O1 code calls libm (``sqrt``, ``fmax``, ``sincos``, ...) with the
#: upper halves of the AVX registers dirty: on the flexible `rest` Hamiltonian (AMD EPYC, GCC
#: 12, 2026-12-25) the right-hand side took 6.4-6.8 us per node against 1.04 us with the
#: pragma (1.11 us at -O2), and the Jacobian 26.6-29.3 us against 20.5 us (22 us at -O2); the
#: compile 29.6-34.1 s against 26.2-27.6 s, the numbers the same bit for bit. Other compilers
#: ignore it.
SIMD_PRELUDE = r"""
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize ("expensive-optimizations")
#endif
#include <math.h>
typedef double v4 __attribute__((vector_size(32)));
typedef long long vl4 __attribute__((vector_size(32)));
#define VB(x) ((v4){(x), (x), (x), (x)})
/* a comparison's lanes as CasADi's 1.0 / 0.0 */
static inline v4 vbool(vl4 m) { return __builtin_convertvector(-m, v4); }
/* if_else: x where c is nonzero (NaN included, as the scalar ternary), else y */
static inline v4 vsel(v4 c, v4 x, v4 y) { vl4 m = (c != 0.0); return (v4)(((vl4)x & m) | ((vl4)y & ~m)); }
static inline v4 vsq(v4 x) { return x * x; }
static inline double sign1(double x) { return x < 0 ? -1.0 : (x > 0 ? 1.0 : x); }
#define LANES1(f, x) ((v4){f((x)[0]), f((x)[1]), f((x)[2]), f((x)[3])})
#define LANES2(f, x, y) ((v4){f((x)[0], (y)[0]), f((x)[1], (y)[1]), f((x)[2], (y)[2]), f((x)[3], (y)[3])})
"""

#: The exported driver of one rewritten function (placeholders: NAME, NY, NP, NNZ).
DRIVER = r"""
void NAME_nodes(long m, const double *y, const double *p, double *out, const long *pos, long stride)
{
    v4 yb[NY], pb[NP + 1], ob[NNZ];
    for (long k = 0; k < NP; ++k) pb[k] = VB(p[k]);
    for (long i = 0; i < m; i += 4) {
        for (int lane = 0; lane < 4; ++lane) {
            long node = i + lane < m ? i + lane : m - 1;
            for (long k = 0; k < NY; ++k) yb[k][lane] = y[node * NY + k];
        }
        NAME_v4(yb, pb, ob);
        for (int lane = 0; lane < 4 && i + lane < m; ++lane) {
            double *o = out + (i + lane) * stride;
            for (long k = 0; k < NNZ; ++k) o[pos[k]] = ob[k][lane];
        }
    }
}
"""

#: A version of the rewrite, part of every fingerprint of a vectorised library.
VERSION = "simd-2"


class UnsupportedCode(BuildError):
    """The scalar code has a statement the rewrite does not know, or a Function of a shape it does
    not map (the caller compiles the scalar code instead)."""


_A = r"a[0-9]+"
_NUM = r"-?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:e[+-]?[0-9]+)?"
_OP = rf"(?:{_A}|{_NUM})"


def _v(operand: str) -> str:
    """A vector operand: a variable as it is, a number broadcast to the four lanes."""
    return operand if re.fullmatch(_A, operand) else f"VB({operand})"


def _logical(m) -> str:
    op = "&" if m[3] == "&&" else "|"
    return f"{m[1]}=vbool(({_v(m[2])}!=0.0){op}({_v(m[4])}!=0.0));"


#: (statement pattern, its vector form) for every statement CasADi emits in an SX function body.
_RULES = (
    (rf"({_A})=arg\[([01])\]\? arg\[\2\]\[(\d+)\] : 0;", lambda m: f"{m[1]}={'yb' if m[2] == '0' else 'pb'}[{m[3]}];"),
    (rf"({_A})=({_NUM});", lambda m: f"{m[1]}=VB({m[2]});"),
    (rf"({_A})=\(({_OP})([-+*/])({_OP})\);", lambda m: f"{m[1]}=({_v(m[2])}{m[3]}{_v(m[4])});"),
    (rf"({_A})=\(({_OP})(<=|<|==|!=)({_OP})\);", lambda m: f"{m[1]}=vbool({_v(m[2])}{m[3]}{_v(m[4])});"),
    (rf"({_A})=\(({_OP})(&&|\|\|)({_OP})\);", _logical),
    (rf"({_A})=\(!({_OP})\);", lambda m: f"{m[1]}=vbool({_v(m[2])}==0.0);"),
    (rf"({_A})=\(-({_A})\);", lambda m: f"{m[1]}=(-{m[2]});"),
    (rf"({_A})=\(({_OP})\?({_OP}):({_OP})\);", lambda m: f"{m[1]}=vsel({_v(m[2])},{_v(m[3])},{_v(m[4])});"),
    (rf"({_A})=casadi_sq\(({_OP})\);", lambda m: f"{m[1]}=vsq({_v(m[2])});"),
    (rf"({_A})=casadi_sign\(({_OP})\);", lambda m: f"{m[1]}=LANES1(sign1,{_v(m[2])});"),
    # casadi_fabs is fabs; casadi_fmax and casadi_fmin are fmax and fmin
    (rf"({_A})=(?:casadi_(?=fabs))?({'|'.join(UNARY)})\(({_OP})\);", lambda m: f"{m[1]}=LANES1({m[2]},{_v(m[3])});"),
    (rf"({_A})=(?:casadi_)?({'|'.join(BINARY)})\(({_OP}),({_OP})\);",
     lambda m: f"{m[1]}=LANES2({m[2]},{_v(m[3])},{_v(m[4])});"),
    (r"if \(res\[0\]!=0\) res\[0\]\[(\d+)\]=(" + _OP + r");", lambda m: f"ob[{m[1]}]={_v(m[2])};"),
)
_COMPILED_RULES = tuple((re.compile(pattern), form) for pattern, form in _RULES)


def _statement(s: str) -> str:
    """The vector form of one statement of a CasADi function body (raises :class:`UnsupportedCode`)."""
    for pattern, form in _COMPILED_RULES:
        m = pattern.fullmatch(s)
        if m:
            return form(m)
    raise UnsupportedCode(f"a statement the SIMD rewrite does not know: {s[:120]!r}", value=s[:120])


def _function_lines(src: str, name: str) -> list[str]:
    """The stripped lines of the body of the CasADi function that the exported ``name`` calls."""
    m = re.search(rf"CASADI_SYMBOL_EXPORT int {re.escape(name)}\(const casadi_real\*\* arg[^{{]*\{{\s*"
                  rf"return (casadi_f\d+)\(", src)
    if m is None:
        raise UnsupportedCode(f"no exported {name} in the generated code", value=name)
    start = src.index(f"static int {m[1]}(")
    end = src.index("\n}\n", start)
    return [line.strip() for line in src[start:end].splitlines()[1:]]


def _function(src: str, name: str) -> tuple[str, list[str]]:
    """(the local variables as vectors, the statements) of the function the exported ``name`` calls."""
    lines = _function_lines(src, name)
    decls = [ln for ln in lines if ln.startswith("casadi_real ")]
    statements = [ln for ln in lines if ln and not ln.startswith("casadi_real ") and ln != "return 0;"]
    return "\n".join("  v4 " + d[len("casadi_real "):] for d in decls), statements


def check_shape(f: ca.Function) -> tuple[int, int, int]:
    """(n_y, n_p, nnz_out) of a Function the driver maps: a dense column input per node, an
    optional dense column input shared by the nodes, one output.

    Raises:
        UnsupportedCode: Any other shape.
    """
    if f.n_in() not in (1, 2) or f.n_out() != 1:
        raise UnsupportedCode(f"{f.name()} has {f.n_in()} inputs and {f.n_out()} outputs (the driver maps "
                              "one per-node input, an optional shared one and one output)", value=f.name())
    for i in range(f.n_in()):
        sp = f.sparsity_in(i)
        if not (sp.is_dense() and sp.size2() == 1):
            raise UnsupportedCode(f"{f.name()} input {i} is not a dense column", value=f.name())
    return f.nnz_in(0), f.nnz_in(1) if f.n_in() == 2 else 0, f.nnz_out(0)


def vectorized_source(scalar_src: str, functions: list[ca.Function]) -> str:
    """The SIMD C of ``functions`` from their scalar C (as CasADi generated it, one file).

    Raises:
        UnsupportedCode: A statement or a Function shape the rewrite does not know.
    """
    parts = [SIMD_PRELUDE]
    for f in functions:
        ny, n_p, nnz = check_shape(f)
        name = f.name()
        declarations, statements = _function(scalar_src, name)
        body = "\n".join("  " + _statement(s) for s in statements)
        parts.append(f"static void {name}_v4(const v4 *yb, const v4 *pb, v4 *ob) {{\n{declarations}\n{body}\n}}\n")
        parts.append(DRIVER.replace("NAME", name).replace("NNZ", str(nnz)).replace("NY", str(ny))
                     .replace("NP", str(n_p)))
    return "\n".join(parts)


@dataclasses.dataclass(frozen=True)
class NodeKernel:
    """One vectorised Function of a loaded library, called from NumPy.

    Attributes:
        name: The Function's name (the library exports ``<name>_nodes``).
        n_y, n_p: Sizes of the per-node input and of the shared one.
        shape: The output's (rows, columns).
        positions: Where each nonzero of the output goes in a node's row-major dense block.
    """

    name: str
    n_y: int
    n_p: int
    shape: tuple[int, int]
    positions: np.ndarray
    _fn: object = dataclasses.field(repr=False, compare=False)

    def __call__(self, y: np.ndarray, p: np.ndarray | None = None) -> np.ndarray:
        """The output at every node: y (n_y, m) (one column per node), p (n_p,) -> (m, rows, columns)."""
        y = np.ascontiguousarray(np.asarray(y, dtype=float).T)
        m = y.shape[0]
        if y.shape[1] != self.n_y:
            raise ParameterError(f"{self.name}: y must have {self.n_y} rows, got {y.shape[1]}", value=y.shape[1],
                                 name="y")
        p = np.ascontiguousarray(np.zeros(0) if p is None else np.asarray(p, dtype=float).ravel())
        if p.size != self.n_p:
            raise ParameterError(f"{self.name}: p must have {self.n_p} entries, got {p.size}", value=p.size,
                                 name="p")
        out = np.zeros((m,) + self.shape)
        if m:
            self._fn(m, y.ctypes.data, p.ctypes.data, out.ctypes.data, self.positions.ctypes.data,
                     self.shape[0] * self.shape[1])
        return out


def load_kernels(library: Path, functions: list[ca.Function]) -> list[NodeKernel]:
    """The :class:`NodeKernel` of each Function from the vectorised library built from them."""
    lib = ctypes.CDLL(str(library))
    kernels = []
    for f in functions:
        n_y, n_p, _ = check_shape(f)
        fn = getattr(lib, f"{f.name()}_nodes")
        fn.argtypes = [ctypes.c_long, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p,
                       ctypes.c_long]
        fn.restype = None
        sp = f.sparsity_out(0)
        rows, cols = (np.asarray(v, dtype=np.int64) for v in sp.get_triplet())
        positions = np.ascontiguousarray(rows * sp.size2() + cols, dtype=np.int64)
        kernels.append(NodeKernel(f.name(), n_y, n_p, (sp.size1(), sp.size2()), positions, fn))
    return kernels


#: ``python -c SIMD_VM_TEST LIB REF_DIR NAME...``: loads each vectorised Function from LIB by
#: :func:`load_kernels` and its Function from ``REF_DIR/NAME.casadi``, evaluates both at 7
#: seeded sample nodes (uniform in [-1, 1]; 7 so that a partial group of four is covered)
#: and exits non-zero with the largest difference if they disagree beyond rounding.
SIMD_VM_TEST = (
    "import sys, numpy as np, casadi as ca\n"
    "from pathlib import Path\n"
    "from cable_robot.codegen.simd import load_kernels\n"
    "lib, ref = sys.argv[1], sys.argv[2]\n"
    "rng = np.random.default_rng(20261225)\n"
    "fs = [ca.Function.load(ref + '/' + n + '.casadi') for n in sys.argv[3:]]\n"
    "for f, k in zip(fs, load_kernels(Path(lib), fs)):\n"
    "    y = rng.uniform(-1.0, 1.0, (k.n_y, 7))\n"
    "    p = rng.uniform(-1.0, 1.0, k.n_p)\n"
    "    a = k(y, p)\n"
    "    b = np.stack([np.array(ca.densify(f(*([y[:, j], p] if k.n_p else [y[:, j]])))) for j in range(7)])\n"
    "    scale = max(1.0, float(np.nanmax(np.abs(np.where(np.isfinite(b), b, 0.0)), initial=0.0)))\n"
    "    if not np.allclose(a, b, rtol=1e-6, atol=1e-9 * scale, equal_nan=True):\n"
    "        d = float(np.nanmax(np.abs(a - b))) if a.size else 0.0\n"
    "        sys.exit(f'{f.name()} differs from the CasADi virtual machine by {d:.3g} on sample inputs')\n"
)
