"""C99 source of a packed sampled controller: one header, one source (see `fohflc_gym.export`).

The generated ``step`` is the compiled kernel of the controller's kind ported to C operation for
operation: the same expressions with the same parenthesisation (C, like the engine, evaluates
``a + b + c`` as ``(a + b) + c``), Python's ``max``/``min`` as numba evaluates them (``b`` if
``b > a``, else ``a``), the torque clip ``min(max(u, -lim), lim)`` with NaN passing through, the
int-to-float conversions where numba makes them. Compiled without fast-math and without FMA
contraction (`fohflc_gym.export.toolchain.CFLAGS`) it computes the engine's torques bit for
bit in double precision; ``cos``/``sin`` of the model-based kinds come from the C library, as the
engine's do (``docs/results/export/README.md`` says what was checked).

What is emitted as constants: the gains (named as in the gains file), the torque limit, the
coupling, every operator's sections (Tustin second-order sections ``(b0, b1, b2, 1, a1, a2)`` or
the Grunwald-Letnikov weights), the rule tables (paper Tables 2 and 3), and for the model-based
kinds the designer's plant and payload table. Doubles are written with Python's ``repr`` (the
shortest decimal that reads back to the same double; C compilers round decimal literals
correctly); in float precision each double is first rounded to the nearest float.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from fohflc_gym.control.kernels import (
    H_CROSS,
    H_DSRC,
    H_NSOS,
    HYBRID,
    KERNEL_NAMES,
    M_INVDYN,
    M_PAYLOAD,
    M_PLANT,
    MODEL,
    P_LIMIT,
    PID,
    SMC,
    Packed,
    kernel_name,
)
from fohflc_gym.deployment import (
    DEP_CONTROL_DT,
    DEP_DELAY,
    DEP_MODEL,
    DEP_PRED_H,
    DEP_PRED_NSUB,
    DEP_PREDICT,
    DEP_RATE_STEP,
    DEP_SIZE,
    DEP_VEL_POLE,
    DEP_VELOCITY,
)
from fohflc_gym.fuzzy import CFOFLC_RULES, FOFLC_RULES
from fohflc_gym.plant import N_PLANT_PARAMS

#: The arithmetic an export may use.
PRECISIONS = ("double", "float")
#: Names of the gains in ``p[1:15]`` (HYBRID) and ``p[1:7]`` (PID, MODEL), as in gains files.
HYBRID_P_NAMES = ("Kp1", "Kr1", "Ku1", "Kd1", "Kp2", "Kr2", "Ku2",
                  "Kp3", "Kr3", "Ku3", "Kp4", "Kr4", "Ku4", "Kd2")
PID_P_NAMES = ("Kp1", "Ki1", "Kd1", "Kp2", "Ki2", "Kd2")
#: Names of the parameters in ``p[1:9]`` (SMC, `fohflc_gym.control.kernels.smc_sampled`).
SMC_P_NAMES = ("lambda1", "Kd1", "K1", "phi1", "lambda2", "Kd2", "K2", "phi2")
#: The designer's plant in ``p[M_PLANT:M_PAYLOAD]`` (fohflc_gym.plant layout).
PLANT_NAMES = ("M1", "M2", "L1", "L2", "LC1", "LC2", "I11", "I22", "B11", "B21", "G", "GON1",
               "GON2")
#: The four operator slots of the hybrid kernel, in its stacking order.
HYBRID_SLOTS = (("D1", "D^gamma1 on e1", "de1"), ("D2", "D^gamma2 on e2", "de2"),
                ("O1", "the operator on the fuzzy output y1", "y1"),
                ("O2", "the operator on the fuzzy output y2", "y2"))
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")

assert len(PLANT_NAMES) == N_PLANT_PARAMS


def c_identifier(name: str) -> str:
    """``name`` checked as the middle part of the C names ``fohflc_<name>_step``; a kind name
    such as ``pd-gravity`` becomes ``pd_gravity``. ValueError if it is not an identifier."""
    if not isinstance(name, str):
        raise ValueError(f"name must be a string, got {name!r}")
    ident = name.replace("-", "_")
    if not _IDENT.match(ident):
        raise ValueError(f"name must be a C identifier (letters, digits, _; not starting with a "
                         f"digit), got {name!r}")
    return ident


def header_name(name: str) -> str:
    return f"fohflc_{name}.h"


def source_name(name: str) -> str:
    return f"fohflc_{name}.c"


def library_name(name: str, tag: str) -> str:
    """The shared library built from an export; ``tag`` (a hash of the source) keeps a rebuilt
    library from being confused with one a process has already loaded."""
    return f"libfohflc_{name}-{tag}.so"


@dataclass(frozen=True)
class ExportSpec:
    """What `generate` needs.

    Parameters
    ----------
    name
        C identifier part (`c_identifier`)
    kind
        the controller kind's name (``"fohflc"``), for the comments
    label
        its display name (``"FOHFLC"``)
    packed
        the controller packed for sampled timing at ``control_dt``
    control_dt
        the period the operators are discretised for [s]
    precision
        ``"double"`` or ``"float"``
    banner
        lines for the header comment (gains file, its hash, the export command, ...)
    measurement
        the engine's deployment array (`fohflc_gym.deployment.Deployment.as_array`) when the
        controller includes the measurement-path options (the encoder velocity filter, the
        predictor); None: the law alone
    """

    name: str
    kind: str
    label: str
    packed: Packed
    control_dt: float
    precision: str = "double"
    banner: tuple[str, ...] = field(default_factory=tuple)
    measurement: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "name", c_identifier(self.name))
        m = self.measurement
        if m is not None and not (isinstance(m, np.ndarray) and m.shape == (DEP_SIZE,)):
            raise ValueError(f"measurement must be None or an engine deployment array of "
                             f"shape ({DEP_SIZE},) (Deployment.as_array)")
        if self.precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {PRECISIONS}, got {self.precision!r}")
        if not isinstance(self.packed, Packed):
            raise ValueError("packed must be a Packed controller (ControllerKind.pack)")
        c_generator(self.packed.kind)  # a law without C is refused here, before any work
        if not (isinstance(self.control_dt, float) and math.isfinite(self.control_dt)
                and self.control_dt > 0):
            raise ValueError(f"control_dt must be a finite number > 0 s, got "
                             f"{self.control_dt!r}")


# ---------------------------------------------------------------------------------------------
# Literals


def literal(v: float, precision: str) -> str:
    """``v`` as a C literal of the export's type (exact for doubles, nearest float for float)."""
    v = float(v)
    suffix = ""
    if precision == "float":
        with np.errstate(over="ignore"):
            v = float(np.float32(v))
        suffix = "f"
    if math.isnan(v):
        return "NAN"
    if math.isinf(v):
        return "INFINITY" if v > 0 else "-INFINITY"
    s = repr(v)
    if not any(c in s for c in ".en"):
        s += ".0"
    return s + suffix


def _array(values, precision: str, per_line: int = 4, indent: str = "    ") -> str:
    vals = [literal(x, precision) for x in np.asarray(values, dtype=np.float64).reshape(-1)]
    lines = [indent + ", ".join(vals[i:i + per_line]) for i in range(0, len(vals), per_line)]
    return ",\n".join(lines)


def _int_array(values, per_line: int = 7, indent: str = "    ") -> str:
    vals = [str(int(x)) for x in np.asarray(values).reshape(-1)]
    lines = [indent + ", ".join(vals[i:i + per_line]) for i in range(0, len(vals), per_line)]
    return ",\n".join(lines)


def _sos_table(cname: str, rows: np.ndarray, precision: str, what: str) -> str:
    body = _array(rows, precision, per_line=6)
    return (f"/* {what}: {rows.shape[0]} second-order section(s), rows (b0, b1, b2, 1, a1, a2) "
            f"of\n   (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2), transposed direct form "
            f"II */\nstatic const real {cname}[{rows.size}] = {{\n{body}\n}};\n")


# ---------------------------------------------------------------------------------------------
# C building blocks (the kernel's functions, ported)

_PRELUDE = """\
#include "@HEADER@"

#include <math.h>
#include <string.h>

typedef fohflc_@NAME@_real real;
@REAL_MACROS@

/* Python's max(a, b) and min(a, b) as the engine (numba) evaluates them: b if b > a (b < a),
   else a -- the same operand in every case, NaN and signed zeros included. */
static real rmax(real a, real b) { return b > a ? b : a; }
static real rmin(real a, real b) { return b < a ? b : a; }

/* The torque limit: min(max(u, -lim), lim); NaN passes through (a diverged run stays visible). */
static real clip(real u, real lim) { return rmin(rmax(u, -lim), lim); }
"""

_SOS_STEP = """
/* One sample of a cascade of m second-order sections, transposed direct form II
   (fohflc_gym.fractional.sos_step); z holds 2 states per section, updated in place. */
static real sos_cascade(real u, const real *sos, int m, real *z)
{
    real v = u;
    int i;
    for (i = 0; i < m; ++i) {
        const real *c = sos + 6 * i;
        real y = c[0] * v + z[2 * i];
        z[2 * i] = c[1] * v - c[4] * y + z[2 * i + 1];
        z[2 * i + 1] = c[2] * v - c[5] * y;
        v = y;
    }
    return v;
}
"""

_GL_STEP = """
/* One sample of a Grunwald-Letnikov block (fohflc_gym.fractional._gl_step):
   y = scale * (w0 u + sum_j w_j u[k - j]) over the last nw inputs, held newest first in
   z[2 .. 2 + nw) (a shift register), then the trapezoid integrator dt/2 (1 + z^-1)/(1 - z^-1)
   when trap > 0, whose state is z[0] (its last output) and z[1] (its last input). */
static real gl_step(real u, real w0, real scale, real trap, const real *w, int nw, real *z)
{
    real acc = w0 * u;
    real *x = z + 2;
    real v;
    int r;
    for (r = 0; r < nw; r += 2)
        acc += w[r] * x[r] + w[r + 1] * x[r + 1];
    memmove(x + 1, x, (size_t)(nw - 1) * sizeof(real));
    x[0] = u;
    v = scale * acc;
    if (trap > R(0.0)) {
        real y = z[0] + trap * (v + z[1]);
        z[0] = y;
        z[1] = v;
        return y;
    }
    return v;
}
"""

_CENTROID = """
static int imax(int a, int b) { return b > a ? b : a; }
static int imin(int a, int b) { return b < a ? b : a; }

static const real THIRD = R(1.0) / R(3.0);

/* Moments (int mu du, int u mu du) over u in [0, 1] of max(min(wa, 1 - u), min(wb, u))
   (fohflc_gym.fuzzy._interval_moments). */
static void interval_moments(real wa, real wb, real *m0_out, real *m1_out)
{
    real us, p, m0, m1, q;
    if (wa >= R(0.5) && wb >= R(0.5))
        us = R(0.5);
    else if (wa <= wb)
        us = wa;
    else
        us = R(1.0) - wb;
    p = rmin(us, R(1.0) - wa);
    m0 = wa * p;
    m1 = R(0.5) * wa * p * p;
    if (us > p) {
        real d2 = R(0.5) * (us * us - p * p);
        real d3 = (us * us * us - p * p * p) * THIRD;
        m0 += (us - p) - d2;
        m1 += d2 - d3;
    }
    q = rmax(us, wb);
    if (q > us) {
        m0 += R(0.5) * (q * q - us * us);
        m1 += (q * q * q - us * us * us) * THIRD;
    }
    m0 += wb * (R(1.0) - q);
    m1 += R(0.5) * wb * (R(1.0) - q * q);
    *m0_out = m0;
    *m1_out = m1;
}

/* Clip level of output set k: the max strength of the (<= 4) firing rules that name it. */
static real level(int k, int o0, real w0, int o1, real w1, int o2, real w2, int o3, real w3)
{
    return rmax(rmax(rmax(R(0.0), (real)(o0 == k) * w0), (real)(o1 == k) * w1),
                rmax((real)(o2 == k) * w2, (real)(o3 == k) * w3));
}

/* Exact centroid of the Mamdani min-max aggregated output set for inputs (x1, x2), saturated
   to [-1, 1]; n_sets triangular sets with 50 % overlap per variable, rules[i * n_sets + j] the
   output set of "input 1 is set i AND input 2 is set j" (fohflc_gym.fuzzy.mamdani_centroid). */
static real centroid(real x1, real x2, const int *rules, int n_sets)
{
    int m, i, j, o0, o1, o2, o3, lo, hi, k0, k1, k;
    real s1, s2, t1, t2, u1, u2, w0, w1, w2, w3, h, area, moment, wa, wb;
    if (x1 != x1 || x2 != x2)
        return (real)NAN;
    m = n_sets - 1;
    x1 = rmin(rmax(x1, -R(1.0)), R(1.0));
    x2 = rmin(rmax(x2, -R(1.0)), R(1.0));
    s1 = (x1 + R(1.0)) * R(0.5) * (real)m;
    s2 = (x2 + R(1.0)) * R(0.5) * (real)m;
    i = imin((int)s1, m - 1);
    j = imin((int)s2, m - 1);
    t1 = s1 - (real)i;
    t2 = s2 - (real)j;
    u1 = R(1.0) - t1;
    u2 = R(1.0) - t2;
    o0 = rules[i * n_sets + j];
    o1 = rules[i * n_sets + j + 1];
    o2 = rules[(i + 1) * n_sets + j];
    o3 = rules[(i + 1) * n_sets + j + 1];
    w0 = rmin(u1, u2);
    w1 = rmin(u1, t2);
    w2 = rmin(t1, u2);
    w3 = rmin(t1, t2);
    lo = imin(imin(o0, o1), imin(o2, o3));
    hi = imax(imax(o0, o1), imax(o2, o3));
    k0 = imax(lo - 1, 0);
    k1 = imin(hi, m - 1);
    h = R(2.0) / (real)m;
    area = R(0.0);
    moment = R(0.0);
    wb = level(k0, o0, w0, o1, w1, o2, w2, o3, w3);
    for (k = k0; k <= k1; ++k) {
        wa = wb;
        wb = level(k + 1, o0, w0, o1, w1, o2, w2, o3, w3);
        if (wa > R(0.0) || wb > R(0.0)) {
            real a0, a1;
            interval_moments(wa, wb, &a0, &a1);
            area += a0;
            moment += (-R(1.0) + (real)k * h) * a0 + h * a1;
        }
    }
    if (area <= R(0.0))
        return R(0.0);
    return moment / area;
}
"""

_COMMON_API = """
void fohflc_@NAME@_init(fohflc_@NAME@_state *s)
{
    memset(s, 0, sizeof *s);
}

void fohflc_@NAME@_reset(fohflc_@NAME@_state *s)
{
    int i;
    for (i = 0; i < FOHFLC_@UNAME@_STATE_LEN; ++i)
        s->z[i] = R(0.0);
}

void fohflc_@NAME@_step_obs(fohflc_@NAME@_state *s, const real obs[15], real tau[2])
{
    fohflc_@NAME@_step(s, obs + 4, obs + 6, obs + 8, obs + 10, obs + 12, obs[14], tau);
}

size_t fohflc_@NAME@_state_size(void)
{
    return sizeof(fohflc_@NAME@_state);
}
"""

_STEP_SIGNATURE = ("void fohflc_@NAME@_step(fohflc_@NAME@_state *s, const real q[2], "
                   "const real dq[2],\n                       const real q_ref[2], "
                   "const real dq_ref[2], const real ddq_ref[2],\n"
                   "                       real t, real tau[2])")

_HEADER = """\
@BANNER@
#ifndef FOHFLC_@UNAME@_H
#define FOHFLC_@UNAME@_H

#include <math.h>
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* The arithmetic of this export (precision: @PRECISION@). */
typedef @REAL@ fohflc_@NAME@_real;

/* The sample period the operators are discretised for [s]: call step() exactly this often. */
#define FOHFLC_@UNAME@_CONTROL_DT @DT@
/* The output clip [N m]: |tau_i| <= this (INFINITY: none). */
#define FOHFLC_@UNAME@_TORQUE_LIMIT @LIMIT@
/* Number of reals of operator state. */
#define FOHFLC_@UNAME@_STATE_LEN @NZ@

/* All the controller's memory; owned by the caller (one per controlled arm), no heap. */
typedef struct {
    fohflc_@NAME@_real z[FOHFLC_@UNAME@_STATE_LEN]; /* @STATE_DOC@ */
} fohflc_@NAME@_state;

/* Prepare a state before its first step (zeroes it). */
void fohflc_@NAME@_init(fohflc_@NAME@_state *s);

/* Back to rest (zero input for all past time); call at the start of every run. */
void fohflc_@NAME@_reset(fohflc_@NAME@_state *s);

/* One control sample. Inputs: the measured joint angles q [rad] and rates dq [rad/s], the
   reference angles q_ref [rad], rates dq_ref [rad/s] and accelerations ddq_ref [rad/s^2] (link
   1, link 2 each), the time t since the start of the run [s]. Output: the joint torques
   tau [N m]. Errors are e = q_ref - q and de = dq_ref - dq. @USES@ */
void fohflc_@NAME@_step(fohflc_@NAME@_state *s, const fohflc_@NAME@_real q[2],
                        const fohflc_@NAME@_real dq[2], const fohflc_@NAME@_real q_ref[2],
                        const fohflc_@NAME@_real dq_ref[2],
                        const fohflc_@NAME@_real ddq_ref[2], fohflc_@NAME@_real t,
                        fohflc_@NAME@_real tau[2]);

/* step() on the 15 entries of a fohflc_gym/TwoLinkArm-v0 observation row (e, de, q, dq, q_ref,
   dq_ref, ddq_ref, t): reads q, dq, the reference and t from it (a host-side convenience). */
void fohflc_@NAME@_step_obs(fohflc_@NAME@_state *s, const fohflc_@NAME@_real obs[15],
                            fohflc_@NAME@_real tau[2]);

/* sizeof(fohflc_@NAME@_state), for hosts that allocate states without this header. */
size_t fohflc_@NAME@_state_size(void);

#ifdef __cplusplus
}
#endif

#endif /* FOHFLC_@UNAME@_H */
"""


def _subst(text: str, values: dict[str, str]) -> str:
    for k, v in values.items():
        text = text.replace(f"@{k}@", v)
    leftover = re.search(r"@[A-Z_]+@", text)
    if leftover:
        raise AssertionError(f"unfilled template field {leftover.group(0)}")
    return text


def _real_macros(precision: str) -> str:
    if precision == "double":
        return ("/* R(x): a literal of the export's type. */\n#define R(x) x\n"
                "#define COS cos\n#define SIN sin")
    return ("/* R(x): a literal of the export's type. */\n#define R(x) x##f\n"
            "#define COS cosf\n#define SIN sinf")


# ---------------------------------------------------------------------------------------------
# Kernels


@dataclass
class LawParts:
    """A law's C, as its generator (`C_GENERATORS`) returns it for `generate` to assemble.

    Parameters
    ----------
    tables
        file-scope constants (gains, limits, filter sections), each a C text
    helpers
        file-scope static functions
    body
        the public step, ``void fohflc_@NAME@_step(...)`` with ``@NAME@`` fields left for
        `generate` to fill (see `_pid` for the smallest one)
    state_doc
        what the state array holds, for the header's comment
    uses
        what the step reads, for the header's comment
    structure
        one line per stage of the law, for the header's comment
    """

    tables: list[str]
    helpers: list[str]
    body: str
    state_doc: str
    uses: str
    structure: list[str]


def _gain_consts(p: np.ndarray, names: tuple[str, ...], precision: str) -> str:
    lines = [f"static const real {n} = {literal(p[1 + i], precision)};"
             for i, n in enumerate(names)]
    return "/* Gains (as named in the gains file). */\n" + "\n".join(lines) + "\n"


def _limit_const(p: np.ndarray, precision: str) -> str:
    return (f"/* Torque limit [N m]. */\nstatic const real TORQUE_LIMIT = "
            f"{literal(p[P_LIMIT], precision)};\n")


def _hybrid(pk: Packed, precision: str) -> LawParts:
    p, _sec, sos, _r7, _r3 = pk.ctrl
    tables = [_gain_consts(p, HYBRID_P_NAMES, precision), _limit_const(p, precision)]
    cross = p[H_CROSS] != 0.0
    tables.append("/* C-FOFLC coupling: 1 = cross (C-FOFLC of link i reads the other link's "
                  f"error), 0 = same. */\nstatic const int CROSS = {1 if cross else 0};\n")
    tables.append("/* Paper Table 2 (FOFLC, 7 x 7) and Table 3 (C-FOFLC, 3 x 3): rules[i * n + "
                  "j] = output set\n   for error set i and fractional-rate set j. */\n"
                  f"static const int RULES7[49] = {{\n{_int_array(FOFLC_RULES)}\n}};\n"
                  f"static const int RULES3[9] = {{\n{_int_array(CFOFLC_RULES, 3)}\n}};\n")
    calls = {}
    structure = []
    s = 0
    need_sos = need_gl = False
    rate_src = p[H_DSRC] != 0.0
    for j, (slot, what, fallback) in enumerate(HYBRID_SLOTS):
        m = int(p[H_NSOS + j])
        src = {"D1": "de1" if rate_src else "e1", "D2": "de2" if rate_src else "e2",
               "O1": "y1", "O2": "y2"}[slot]
        if m == 0:
            calls[slot] = fallback
            structure.append(f"{slot} ({what}): none -- "
                             + ("the measured error rate" if slot[0] == "D" else "identity"))
            continue
        blk = sos[s:s + m]
        if blk[0, 3] < 0.0:
            need_gl = True
            n_taps = int(blk[0, 2])
            w = blk[1:, :2].reshape(-1)
            trap = blk[0, 4]
            tables.append(
                f"/* {slot}: {what}, Grunwald-Letnikov, {n_taps} past inputs (weights w_1.."
                f"w_{n_taps}{', then one 0 pad' if w.size > n_taps else ''}), scale dt^-alpha"
                f"{', then the trapezoid integrator' if trap > 0 else ''}. */\n"
                f"static const real {slot}_W0 = {literal(blk[0, 0], precision)};\n"
                f"static const real {slot}_SCALE = {literal(blk[0, 1], precision)};\n"
                f"static const real {slot}_TRAP = {literal(trap, precision)};\n"
                f"static const real {slot}_W[{w.size}] = {{\n{_array(w, precision)}\n}};\n")
            calls[slot] = (f"gl_step({src}, {slot}_W0, {slot}_SCALE, {slot}_TRAP, {slot}_W, "
                           f"{w.size}, s->z + {2 * s})")
            structure.append(f"{slot} ({what}): Grunwald-Letnikov, {n_taps} past inputs")
        else:
            need_sos = True
            tables.append(_sos_table(slot, blk, precision, f"{slot}: {what}, Tustin-Oustaloup"))
            calls[slot] = f"sos_cascade({src}, {slot}, {m}, s->z + {2 * s})"
            structure.append(f"{slot} ({what}): {m} second-order section(s)")
        s += m
    helpers = ([_SOS_STEP] if need_sos else []) + ([_GL_STEP] if need_gl else []) + [_CENTROID]
    body = f"""{_STEP_SIGNATURE}
{{
    const real e1 = q_ref[0] - q[0];
    const real e2 = q_ref[1] - q[1];
    const real de1 = dq_ref[0] - dq[0];
    const real de2 = dq_ref[1] - dq[1];
    real d1, d2, y1, y2, i1, i2, tf1, tf2, c1, c2;
    (void)s;
    (void)ddq_ref;
    (void)t;
    (void)de1;
    (void)de2;
    /* fractional rates of the errors */
    d1 = {calls["D1"]};
    d2 = {calls["D2"]};
    /* FOFLC of each link (Table 2) */
    y1 = centroid(Kp1 * e1, Kr1 * d1, RULES7, 7);
    y2 = centroid(Kp4 * e2, Kr4 * d2, RULES7, 7);
    /* the operators on the fuzzy outputs */
    i1 = {calls["O1"]};
    i2 = {calls["O2"]};
    tf1 = Ku1 * y1 + Kd1 * i1;
    tf2 = Ku4 * y2 + Kd2 * i2;
    /* C-FOFLC of each link (Table 3), eq. 6 */
    if (CROSS) {{
        c1 = Ku2 * centroid(Kp2 * e2, Kr2 * d2, RULES3, 3);
        c2 = Ku3 * centroid(Kp3 * e1, Kr3 * d1, RULES3, 3);
    }} else {{
        c1 = Ku2 * centroid(Kp2 * e1, Kr2 * d1, RULES3, 3);
        c2 = Ku3 * centroid(Kp3 * e2, Kr3 * d2, RULES3, 3);
    }}
    tau[0] = clip(tf1 + c1, TORQUE_LIMIT);
    tau[1] = clip(tf2 + c2, TORQUE_LIMIT);
}}
"""
    return LawParts(tables, helpers, body,
                  f"the operators' section states ({s} sections x 2)" if s else
                  "unused: this controller has no operator sections",
                  "ddq_ref and t are not used by this controller.",
                  [*structure, f"coupling: {'cross' if cross else 'same'}",
                   *(["D1, D2 input: the error rate de (I^(1-gamma) of the rate sensor)"]
                     if p[H_DSRC] != 0.0 else [])])


def _integrators(sos: np.ndarray, precision: str) -> str:
    return (_sos_table("INT1", sos[0:1], precision, "integral of e1, trapezoid (Tustin)")
            + _sos_table("INT2", sos[1:2], precision, "integral of e2, trapezoid (Tustin)"))


def _pid(pk: Packed, precision: str) -> LawParts:
    p, _sec, sos = pk.ctrl[0], pk.ctrl[1], pk.ctrl[2]
    tables = [_gain_consts(p, PID_P_NAMES, precision), _limit_const(p, precision),
              _integrators(sos, precision)]
    body = f"""{_STEP_SIGNATURE}
{{
    const real e1 = q_ref[0] - q[0];
    const real e2 = q_ref[1] - q[1];
    const real de1 = dq_ref[0] - dq[0];
    const real de2 = dq_ref[1] - dq[1];
    real i1, i2;
    (void)ddq_ref;
    (void)t;
    i1 = sos_cascade(e1, INT1, 1, s->z + 0);
    i2 = sos_cascade(e2, INT2, 1, s->z + 2);
    tau[0] = clip(Kp1 * e1 + Ki1 * i1 + Kd1 * de1, TORQUE_LIMIT);
    tau[1] = clip(Kp2 * e2 + Ki2 * i2 + Kd2 * de2, TORQUE_LIMIT);
}}
"""
    return LawParts(tables, [_SOS_STEP], body, "the two integrators' states (2 x 2)",
                  "ddq_ref and t are not used by this controller.",
                  ["integrals of e1, e2: trapezoid rule"])


def _smc(pk: Packed, precision: str) -> LawParts:
    """The C of the ``SMC`` kernel (`fohflc_gym.control.kernels.smc_sampled`).

    Parameters
    ----------
    pk : Packed
        A controller packed for the ``SMC`` kernel.
    precision : str
        ``"double"`` or ``"float"``.

    Returns
    -------
    LawParts
        The parameters and the torque limit as constants, and the step: the kernel's
        expressions in its order (``s = de + lambda e``, ``Kd s + K clip(s / phi, 1)``, the
        clip), so double precision gives its torques bit for bit.
    """
    p = pk.ctrl[0]
    tables = [_gain_consts(p, SMC_P_NAMES, precision).replace(
        "/* Gains (as named in the gains file). */",
        "/* Sliding surface slopes lambda [1/s], gains Kd [N m s/rad], switching gains K [N m],\n"
        "   boundary layers phi [rad/s] (as named in the gains file). */"),
        _limit_const(p, precision)]
    body = f"""{_STEP_SIGNATURE}
{{
    const real e1 = q_ref[0] - q[0];
    const real e2 = q_ref[1] - q[1];
    const real de1 = dq_ref[0] - dq[0];
    const real de2 = dq_ref[1] - dq[1];
    real s1, s2;
    (void)s;
    (void)ddq_ref;
    (void)t;
    /* the sliding variables */
    s1 = de1 + lambda1 * e1;
    s2 = de2 + lambda2 * e2;
    /* linear part plus the switching term, saturated inside the boundary layer */
    tau[0] = clip(Kd1 * s1 + K1 * clip(s1 / phi1, R(1.0)), TORQUE_LIMIT);
    tau[1] = clip(Kd2 * s2 + K2 * clip(s2 / phi2, R(1.0)), TORQUE_LIMIT);
}}
"""
    return LawParts(tables, [], body, "unused: this controller has no states",
                    "ddq_ref and t are not used by this controller.",
                    ["law: sliding mode, s = de + lambda e, tau = Kd s + K sat(s / phi)"])


_PAYLOAD_AT = """
/* The designer's payload m_o(t) [kg] (fohflc_gym.payload.payload_at). */
static real payload_at(real t)
{
    int i = 0;
    if (t <= PAY_T[0] || PAY_K == 1)
        return PAY_V[0];
    if (t >= PAY_T[PAY_K - 1])
        return PAY_V[PAY_K - 1];
    while (t >= PAY_T[i + 1])
        ++i;
    if (!PAY_LINEAR)
        return PAY_V[i];
    {
        real f = (t - PAY_T[i]) / (PAY_T[i + 1] - PAY_T[i]);
        return PAY_V[i] + f * (PAY_V[i + 1] - PAY_V[i]);
    }
}
"""


def _model(pk: Packed, precision: str) -> LawParts:
    p, _sec, sos = pk.ctrl[0], pk.ctrl[1], pk.ctrl[2]
    invdyn = p[M_INVDYN] != 0.0
    plant = p[M_PLANT:M_PAYLOAD]
    tab = p[M_PAYLOAD:]
    k = int(tab[1])
    linear = tab[0] != 0.0
    tables = [_gain_consts(p, PID_P_NAMES, precision), _limit_const(p, precision),
              _integrators(sos, precision)]
    tables.append("/* 1: computed torque M^(q) (ddq_ref + v) + c^(q, dq) + b^ dq + g^(q); 0: PD "
                  f"with gravity compensation v + g^(q). */\nstatic const int INVDYN = "
                  f"{1 if invdyn else 0};\n")
    tables.append("/* The designer's plant (eq. 1, Table 1 layout of fohflc_gym.plant): masses "
                  "[kg], lengths [m],\n   inertias [kg m^2], frictions [N m s/rad], g [m/s^2], "
                  "gravity switches of joints 1, 2. */\n"
                  + "\n".join(f"static const real PL_{n} = {literal(v, precision)};"
                              for n, v in zip(PLANT_NAMES, plant, strict=True)) + "\n")
    tables.append(f"/* The designer's payload table: {k} breakpoint(s), "
                  f"{'linear between them' if linear else 'held from each'} [s, kg]. */\n"
                  f"static const int PAY_LINEAR = {1 if linear else 0};\n"
                  f"static const int PAY_K = {k};\n"
                  f"static const real PAY_T[{k}] = {{\n{_array(tab[2:2 + k], precision)}\n}};\n"
                  f"static const real PAY_V[{k}] = {{\n"
                  f"{_array(tab[2 + k:2 + 2 * k], precision)}\n}};\n")
    body = f"""{_STEP_SIGNATURE}
{{
    const real q1 = q[0], q2 = q[1], w1 = dq[0], w2 = dq[1];
    const real e1 = q_ref[0] - q1;
    const real e2 = q_ref[1] - q2;
    const real de1 = dq_ref[0] - w1;
    const real de2 = dq_ref[1] - w2;
    real i1, i2, mo, z22, hc, z11_0, ga, gb, v1, v2, a2g, g11, g1, g2, u1, u2;
    i1 = sos_cascade(e1, INT1, 1, s->z + 0);
    i2 = sos_cascade(e2, INT2, 1, s->z + 2);
    /* the designer's model at the payload of time t (fohflc_gym.plant.plant_coefs) */
    mo = payload_at(t);
    z22 = PL_I22 + PL_M2 * (PL_LC2 * PL_LC2) + mo * (PL_L2 * PL_L2);
    hc = PL_M2 * PL_L1 * PL_LC2 + mo * PL_L1 * PL_L2;
    z11_0 = PL_I11 + PL_M1 * (PL_LC1 * PL_LC1) + (PL_M2 + mo) * (PL_L1 * PL_L1);
    ga = (PL_M2 * PL_LC2 + mo * PL_L2) * PL_G;
    gb = (PL_M1 * PL_LC1 + (PL_M2 + mo) * PL_L1) * PL_G;
    v1 = Kp1 * e1 + Ki1 * i1 + Kd1 * de1;
    v2 = Kp2 * e2 + Ki2 * i2 + Kd2 * de2;
    /* gravity g^(q) */
    a2g = ga * COS(q1 + q2);
    g11 = gb * COS(q1) + a2g;
    g1 = PL_GON1 * g11;
    g2 = PL_GON2 * a2g;
    if (INVDYN) {{
        const real a1 = ddq_ref[0] + v1;
        const real a2 = ddq_ref[1] + v2;
        /* mass matrix M^(q) and Coriolis/centrifugal terms c^(q, dq) */
        const real z12 = z22 + hc * COS(q2);
        const real z11 = z11_0 + R(2.0) * z12 - z22;
        const real h = hc * SIN(q2);
        const real c1 = -h * (R(2.0) * w1 + w2) * w2;
        const real c2 = h * w1 * w1;
        u1 = z11 * a1 + z12 * a2 + c1 + PL_B11 * w1 + g1;
        u2 = z12 * a1 + z22 * a2 + c2 + PL_B21 * w2 + g2;
    }} else {{
        u1 = v1 + g1;
        u2 = v2 + g2;
    }}
    tau[0] = clip(u1, TORQUE_LIMIT);
    tau[1] = clip(u2, TORQUE_LIMIT);
}}
"""
    return LawParts(tables, [_SOS_STEP, _PAYLOAD_AT], body,
                  "the two integrators' states (2 x 2)",
                  "t selects the designer's payload." if k > 1 else
                  "t is not used (the designer's payload is constant).",
                  [f"law: {'computed torque' if invdyn else 'PD with gravity compensation'}",
                   "integrals of e1, e2: trapezoid rule",
                   f"designer's payload: {k} breakpoint(s)"])


# ---------------------------------------------------------------------------------------------
# The measurement path: the encoder velocity filter and the predictor (fohflc_gym.engine.measure)
# in front of the law, and the actuator model (engine.actuate) behind it, whose output the
# predictor integrates.

#: Reals of measurement-path state after the law's: previous angles, filter outputs, the last
#: applied torque, the sample count, then the ring of applied torques (2 per delay period).
MEAS_FIXED = 7


def measurement_len(dep: np.ndarray | None) -> int:
    """Reals of measurement-path state of an export (0 without the options)."""
    if dep is None:
        return 0
    return MEAS_FIXED + 2 * max(int(dep[DEP_DELAY]), 1)


def state_len(spec: ExportSpec) -> int:
    """``FOHFLC_<NAME>_STATE_LEN``: the law's operator states, then the measurement path's."""
    return 2 * max(int(spec.packed.n_sos), 1) + measurement_len(spec.measurement)


_PREDICT = """
/* The designer's model's terms that depend on the payload only (fohflc_gym.plant.plant_coefs):
   pc = (z22, hc, z11_0, ga, gb). */
static void pred_coefs(real mo, real pc[5])
{
    pc[0] = PP_I22 + PP_M2 * (PP_LC2 * PP_LC2) + mo * (PP_L2 * PP_L2);
    pc[1] = PP_M2 * PP_L1 * PP_LC2 + mo * PP_L1 * PP_L2;
    pc[2] = PP_I11 + PP_M1 * (PP_LC1 * PP_LC1) + (PP_M2 + mo) * (PP_L1 * PP_L1);
    pc[3] = (PP_M2 * PP_LC2 + mo * PP_L2) * PP_G;
    pc[4] = (PP_M1 * PP_LC1 + (PP_M2 + mo) * PP_L1) * PP_G;
}

/* The state derivative of eq. 1 on the designer's model under torques (u1, u2)
   (fohflc_gym.plant.accel_coefs, Cramer's rule). */
static void pred_deriv(const real x[4], real u1, real u2, const real pc[5], real k[4])
{
    const real z12 = pc[0] + pc[1] * COS(x[1]);
    const real z11 = pc[2] + R(2.0) * z12 - pc[0];
    const real h = pc[1] * SIN(x[1]);
    const real c1 = -h * (R(2.0) * x[2] + x[3]) * x[3];
    const real c2 = h * x[2] * x[2];
    const real a2g = pc[3] * COS(x[0] + x[1]);
    const real g11 = pc[4] * COS(x[0]) + a2g;
    const real g1 = PP_GON1 * g11;
    const real g2 = PP_GON2 * a2g;
    const real r1 = u1 - c1 - PP_B11 * x[2] - g1;
    const real r2 = u2 - c2 - PP_B21 * x[3] - g2;
    const real det = z11 * pc[0] - z12 * z12;
    k[0] = x[2];
    k[1] = x[3];
    k[2] = (pc[0] * r1 - z12 * r2) / det;
    k[3] = (z11 * r2 - z12 * r1) / det;
}

/* Advance x (the measurement of plant step k0) by n control periods under the applied torques
   ring[(first + i) % PRED_D], by RK4 at PRED_H (fohflc_gym.engine.predict, operation for
   operation). */
static void predict(real x[4], long k0, long n, const real *ring, long first)
{
    const real h = PRED_H;
    const real h2 = R(0.5) * h;
    const real h6 = h / R(6.0);
    real k1[4], k2[4], k3[4], k4[4], xs[4], pc[5], pch[5], pce[5];
    long k = k0, i, sub;
    int q;
    for (i = 0; i < n; ++i) {
        const long r = (first + i) % PRED_D;
        const real u1 = ring[2 * r] + R(0.0);
        const real u2 = ring[2 * r + 1] + R(0.0);
        pred_coefs(pred_payload_at((real)k * h), pc);
        for (sub = 0; sub < PRED_NSUB; ++sub) {
            const real t = (real)k * h;
            const real t_end = t + h;
            pred_coefs(pred_payload_at(t + R(0.5) * h), pch);
            pred_coefs(pred_payload_at(t_end), pce);
            pred_deriv(x, u1, u2, pc, k1);
            for (q = 0; q < 4; ++q)
                xs[q] = x[q] + h2 * k1[q];
            pred_deriv(xs, u1, u2, pch, k2);
            for (q = 0; q < 4; ++q)
                xs[q] = x[q] + h2 * k2[q];
            pred_deriv(xs, u1, u2, pch, k3);
            for (q = 0; q < 4; ++q)
                xs[q] = x[q] + h * k3[q];
            pred_deriv(xs, u1, u2, pce, k4);
            for (q = 0; q < 4; ++q)
                x[q] = x[q] + h6 * (k1[q] + R(2.0) * (k2[q] + k3[q]) + k4[q]);
            ++k;
            if ((real)k * h == t_end) {
                for (q = 0; q < 5; ++q)
                    pc[q] = pce[q];
            } else {
                pred_coefs(pred_payload_at((real)k * h), pc);
            }
        }
    }
}
"""

_FRONT = """
/* One control sample: the measurement path (the encoder velocity filter, the predictor), the
   law, then the actuator's clip and slew limit, whose output the predictor integrates. The
   inputs are what the sensors give: the encoder angles q and the rate sensor's dq (@DQ_USE@),
   both as old as the measurement delay. */
@SIGNATURE@
{
    real *m = s->z + MEAS_AT;
    const long j = (long)m[6];
    real x[4];
    real u1, u2;
    x[0] = q[0];
    x[1] = q[1];
    x[2] = dq[0];
    x[3] = dq[1];
    if (VEL_ON) {
        if (j == 0) {
            m[0] = x[0];
            m[1] = x[1];
            m[2] = R(0.0);
            m[3] = R(0.0);
        }
        x[2] = VEL_A * m[2] + (R(1.0) - VEL_A) * ((x[0] - m[0]) / CONTROL_DT);
        x[3] = VEL_A * m[3] + (R(1.0) - VEL_A) * ((x[1] - m[1]) / CONTROL_DT);
        m[0] = x[0];
        m[1] = x[1];
        m[2] = x[2];
        m[3] = x[3];
    }
    if (PRED_ON) {
        const long n = j < PRED_D ? j : PRED_D;
        if (n > 0) {
            real *ring = m + MEAS_FIXED;
            const long slot = (j - 1) % PRED_D;
            ring[2 * slot] = m[4];
            ring[2 * slot + 1] = m[5];
            predict(x, (j - n) * PRED_NSUB, n, ring, (j - n) % PRED_D);
        }
    }
    law(s, x, x + 2, q_ref, dq_ref, ddq_ref, t, tau);
    /* the torque the actuator applies (fohflc_gym.engine.actuate) */
    u1 = clip(tau[0], TORQUE_LIMIT);
    u2 = clip(tau[1], TORQUE_LIMIT);
    if (SLEW_ON) {
        u1 = m[4] + clip(u1 - m[4], SLEW_STEP);
        u2 = m[5] + clip(u2 - m[5], SLEW_STEP);
    }
    m[4] = u1;
    m[5] = u2;
    m[6] = (real)(j + 1);
}
"""


def _measurement(dep: np.ndarray, law_len: int, precision: str) -> tuple[list[str], list[str],
                                                                          str, list[str]]:
    """(tables, helpers, the public step, structure lines) of the measurement path."""
    vel = dep[DEP_VELOCITY] != 0.0
    pred = dep[DEP_PREDICT] != 0.0
    d = max(int(dep[DEP_DELAY]), 1)
    slew = math.isfinite(dep[DEP_RATE_STEP])

    def lit(v) -> str:
        return literal(float(v), precision)

    tables = [
        "/* The measurement path's state: s->z[MEAS_AT ..] holds the previous angles, the velocity"
        "\n   filter's outputs, the last applied torque, the sample count and the ring of applied"
        "\n   torques. */\n"
        f"#define MEAS_AT {law_len}\n#define MEAS_FIXED {MEAS_FIXED}\n"
        f"/* The encoder velocity: 1 = on, a low-pass a = exp(-cutoff dt) of the backward "
        f"difference. */\nstatic const int VEL_ON = {1 if vel else 0};\n"
        f"static const real VEL_A = {lit(dep[DEP_VEL_POLE])};\n"
        f"static const real CONTROL_DT = {lit(dep[DEP_CONTROL_DT])};\n"
        f"/* The predictor: 1 = on, over a delay of PRED_D periods, RK4 steps of PRED_H [s], "
        f"PRED_NSUB per period. */\nstatic const int PRED_ON = {1 if pred else 0};\n"
        f"static const long PRED_D = {d};\nstatic const long PRED_NSUB = "
        f"{max(int(dep[DEP_PRED_NSUB]), 1)};\nstatic const real PRED_H = "
        f"{lit(dep[DEP_PRED_H])};\n"
        f"/* The actuator: the slew limit per sample [N m] (SLEW_ON = 0: none). */\n"
        f"static const int SLEW_ON = {1 if slew else 0};\n"
        f"static const real SLEW_STEP = {lit(dep[DEP_RATE_STEP]) if slew else 'R(0.0)'};\n"]
    helpers: list[str] = []
    structure = []
    if vel:
        structure.append("measurement: the rates from the encoder (low-passed difference, "
                         f"a = {float(dep[DEP_VEL_POLE])!r})")
    if pred:
        model = dep[DEP_MODEL:]
        plant = model[:N_PLANT_PARAMS]
        tab = model[N_PLANT_PARAMS:]
        k = int(tab[1])
        tables.append(
            "/* The predictor's model: the designer's plant (fohflc_gym.plant layout) and "
            "payload table. */\n"
            + "\n".join(f"static const real PP_{n} = {literal(v, precision)};"
                        for n, v in zip(PLANT_NAMES, plant, strict=True)) + "\n"
            f"static const int PP_PAY_LINEAR = {1 if tab[0] != 0.0 else 0};\n"
            f"static const int PP_PAY_K = {k};\n"
            f"static const real PP_PAY_T[{k}] = {{\n{_array(tab[2:2 + k], precision)}\n}};\n"
            f"static const real PP_PAY_V[{k}] = {{\n"
            f"{_array(tab[2 + k:2 + 2 * k], precision)}\n}};\n")
        helpers += [_PAYLOAD_AT.replace("payload_at", "pred_payload_at")
                    .replace("PAY_", "PP_PAY_"), _PREDICT]
        structure.append(f"measurement: the predictor over {int(dep[DEP_DELAY])} period(s) on "
                         "the designer's model")
    else:
        helpers.append("\nstatic void predict(real x[4], long k0, long n, const real *ring, "
                       "long first)\n{\n    (void)x;\n    (void)k0;\n    (void)n;\n"
                       "    (void)ring;\n    (void)first;\n}\n")
    structure.append("actuator model: the clip" + (" and the slew limit" if slew else ""))
    # the public step keeps its @NAME@ fields for generate's substitution
    step = _FRONT.replace("@SIGNATURE@", _STEP_SIGNATURE).replace(
        "@DQ_USE@", "not read: the rates come from the encoder" if vel else "read")
    return tables, helpers, step, structure


#: ``generator(packed, precision) -> LawParts``: the C of each kernel that has one, beside
#: the numba code it ports operation for operation (`register_c_generator`).
C_GENERATORS: dict[int, Callable[[Packed, str], LawParts]] = {
    HYBRID: _hybrid, PID: _pid, MODEL: _model, SMC: _smc}


def register_c_generator(kernel: int, generator: Callable[[Packed, str], LawParts],
                         name: str | None = None) -> None:
    """Make the kernel with code ``kernel`` exportable: its C is ``generator``'s.

    A new law registers its generator beside its numba kernel; `generate` dispatches on the
    packed controller's kernel, so every kind on that kernel then exports.

    Parameters
    ----------
    kernel : int
        The kernel's code (`fohflc_gym.control.kernels.KERNELS`).
    generator : callable
        ``(packed, precision) -> LawParts``: the law's C, a port of the kernel in the same
        order of operations (bit for bit in double precision).
    name : str, optional
        The kernel's name, if `fohflc_gym.control.kernels.KERNEL_NAMES` has none.

    Raises
    ------
    ValueError
        ``generator`` is not callable.
    """
    if not callable(generator):
        raise ValueError(f"the C generator of kernel {kernel} must be callable, got "
                         f"{type(generator).__name__}")
    C_GENERATORS[kernel] = generator
    if name is not None:
        KERNEL_NAMES.setdefault(kernel, name)


def c_generator(kernel: int) -> Callable[[Packed, str], LawParts]:
    """The C generator of ``kernel``; ValueError (one line naming what is missing) if none.

    Parameters
    ----------
    kernel : int
        The kernel's code.

    Returns
    -------
    callable
        Its generator (`C_GENERATORS`).

    Raises
    ------
    ValueError
        The kernel has no C generator.
    """
    try:
        return C_GENERATORS[kernel]
    except (KeyError, TypeError):
        raise ValueError(f"the {kernel_name(kernel)} kernel has no C generator, so its laws "
                         f"cannot be exported: register one beside its numba kernel with "
                         f"fohflc_gym.export.codegen.register_c_generator (exportable: "
                         f"{', '.join(kernel_name(k) for k in C_GENERATORS)})") from None


def exportable(kind) -> bool:
    """Whether controller kind ``kind`` (a `fohflc_gym.control.base.ControllerKind`) has C.

    Parameters
    ----------
    kind : ControllerKind
        The kind.

    Returns
    -------
    bool
        Its kernel has a C generator (`C_GENERATORS`).
    """
    return kind.kernel in C_GENERATORS


def _parts(pk: Packed, precision: str) -> LawParts:
    return c_generator(pk.kind)(pk, precision)


def _comment(lines: list[str]) -> str:
    out = ["/*"]
    for line in lines:
        out.append(" *" + (" " + line if line else ""))
    out.append(" */")
    return "\n".join(out)


def generate(spec: ExportSpec) -> dict[str, str]:
    """The header and source of ``spec``: ``{file name: text}``.

    Deterministic: the same spec gives the same bytes (no dates; the provenance record with
    the date goes into the export's ``export.json``).
    """
    pk = spec.packed
    parts = _parts(pk, spec.precision)
    name = spec.name
    real = "double" if spec.precision == "double" else "float"
    n_z = state_len(spec)
    if spec.measurement is not None:
        tabs, helps, step, struct = _measurement(spec.measurement, 2 * max(int(pk.n_sos), 1),
                                                 spec.precision)
        head = "void fohflc_@NAME@_step("
        assert parts.body.startswith(head)
        # the law becomes a static function behind the measurement path's public step
        law = ("static void law(" + parts.body[len(head):]).replace(
            "\n                       ", "\n         ")
        parts = LawParts(parts.tables + tabs, parts.helpers + helps, law + step,
                       parts.state_doc + ", then the measurement path's",
                       parts.uses, parts.structure + struct)
    banner_lines = [
        f"{header_name(name)}, {source_name(name)}:",
        f"the {spec.label} controller (kind {spec.kind!r}, {kernel_name(pk.kind)} kernel) as "
        "C99, exported by fohflc-gym",
        "(`fohflc export`). Self-contained: the C standard library only, no heap, no global",
        f"mutable state; all state lives in the caller's fohflc_{name}_state.",
        "",
        *spec.banner,
        f"control period: {spec.control_dt!r} s; precision: {spec.precision}",
        *[f"structure: {s}" for s in parts.structure],
        "",
        "Build: cc -std=c99 -O2 -ffp-contract=off -c " + source_name(name)
        + " (no -ffast-math: it would",
        "change the torques); link with -lm.",
    ]
    banner = _comment(banner_lines)
    values = {
        "NAME": name, "UNAME": name.upper(), "HEADER": header_name(name), "REAL": real,
        "PRECISION": spec.precision, "DT": repr(float(spec.control_dt)),
        "LIMIT": literal(pk.ctrl[0][P_LIMIT], "double"), "NZ": str(n_z),
        "STATE_DOC": parts.state_doc, "USES": parts.uses, "BANNER": banner,
        "REAL_MACROS": _real_macros(spec.precision),
    }
    header = _subst(_HEADER, values)
    source = "\n".join([
        banner, "",
        _subst(_PRELUDE, values),
        "/* ---- constants ---------------------------------------------------------------- */",
        "",
        "\n".join(parts.tables),
        "/* ---- the kernel ----------------------------------------------------------------- */",
        "".join(_subst(h, values) for h in parts.helpers),
        _subst(parts.body, values),
        _subst(_COMMON_API, values),
    ])
    return {header_name(name): header, source_name(name): source}


__all__ = ["PRECISIONS", "ExportSpec", "c_identifier", "generate", "header_name",
           "library_name", "literal", "source_name"]
