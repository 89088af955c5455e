"""Probe: the exact centroid for 4 candidates at once, branch-free, in lane loops.

The structure-of-arrays idea of docs/scaling.md needs the Mamdani centroid to vectorise across
candidates. This writes it the obvious numba way (every interval of the output universe, clip
levels as products and max, the interval moments with selects, loops over 4 lanes of small
arrays), checks it against :func:`fohflc_gym.fuzzy.mamdani_centroid` bit for bit and times both
per call. Run ``python benchmarks/lanes_probe.py``; it prints mismatches (must be 0) and ns per
call for random and smooth inputs, 7 and 3 sets. Not a benchmark of the engine: a record of why
the engine does not do this (yet).
"""

from __future__ import annotations

import time

import numpy as np
from numba import njit

from fohflc_gym.control.kernels import RULES3, RULES7
from fohflc_gym.fuzzy import mamdani_centroid

L = 4

@njit(cache=True, inline="always")
def _mom(wa, wb):
    us = 0.5 if (wa >= 0.5 and wb >= 0.5) else (wa if wa <= wb else 1.0 - wb)
    p = min(us, 1.0 - wa)
    m0 = wa * p
    m1 = 0.5 * wa * p * p
    d2 = 0.5 * (us * us - p * p)
    d3 = (us * us * us - p * p * p) * (1.0 / 3.0)
    a = us > p
    m0 = m0 + (((us - p) - d2) if a else 0.0)
    m1 = m1 + ((d2 - d3) if a else 0.0)
    q = max(us, wb)
    b = q > us
    m0 = m0 + ((0.5 * (q * q - us * us)) if b else 0.0)
    m1 = m1 + (((q * q * q - us * us * us) * (1.0 / 3.0)) if b else 0.0)
    m0 += wb * (1.0 - q)
    m1 += 0.5 * wb * (1.0 - q * q)
    return m0, m1

@njit(cache=True)
def mam4(X1, X2, rules, n_sets, out, OUTS, W, A, M):
    # X1, X2, out: (L,); OUTS (rule outputs): (4, L) int64; W: (4, L); A, M: (L,)
    m = n_sets - 1
    h = 2.0 / m
    for ln in range(L):
        x1 = min(max(X1[ln], -1.0), 1.0)
        x2 = min(max(X2[ln], -1.0), 1.0)
        s1 = (x1 + 1.0) * 0.5 * m
        s2 = (x2 + 1.0) * 0.5 * m
        i = min(int(s1), m - 1)
        j = min(int(s2), m - 1)
        t1 = s1 - i
        t2 = s2 - j
        u1 = 1.0 - t1
        u2 = 1.0 - t2
        OUTS[0, ln] = rules[i, j]
        OUTS[1, ln] = rules[i, j + 1]
        OUTS[2, ln] = rules[i + 1, j]
        OUTS[3, ln] = rules[i + 1, j + 1]
        W[0, ln] = min(u1, u2)
        W[1, ln] = min(u1, t2)
        W[2, ln] = min(t1, u2)
        W[3, ln] = min(t1, t2)
        A[ln] = 0.0
        M[ln] = 0.0
    for k in range(m):
        for ln in range(L):
            o0, o1, o2, o3 = OUTS[0, ln], OUTS[1, ln], OUTS[2, ln], OUTS[3, ln]
            w0, w1, w2, w3 = W[0, ln], W[1, ln], W[2, ln], W[3, ln]
            wa = max(max(max(0.0, (o0 == k) * w0), (o1 == k) * w1),
                     max((o2 == k) * w2, (o3 == k) * w3))
            k1 = k + 1
            wb = max(max(max(0.0, (o0 == k1) * w0), (o1 == k1) * w1),
                     max((o2 == k1) * w2, (o3 == k1) * w3))
            a0, a1 = _mom(wa, wb)
            A[ln] += a0
            M[ln] += (-1.0 + k * h) * a0 + h * a1
    for ln in range(L):
        a = A[ln]
        r = M[ln] / a if a > 0.0 else 0.0
        out[ln] = r if (X1[ln] == X1[ln] and X2[ln] == X2[ln]) else np.nan

@njit(cache=True)
def bench4(X1, X2, rules, reps):
    n = X1.shape[0] // L
    out, A, M = np.empty(L), np.empty(L), np.empty(L)
    OUTS, W = np.empty((4, L), dtype=np.int64), np.empty((4, L))
    s = 0.0
    for _ in range(reps):
        for b in range(n):
            mam4(X1[b*L:(b+1)*L], X2[b*L:(b+1)*L], rules, rules.shape[0], out, OUTS, W, A, M)
            for ln in range(L):
                s += out[ln]
    return s

@njit(cache=True)
def bench1(X1, X2, rules, reps):
    s = 0.0
    for _ in range(reps):
        for i in range(X1.shape[0]):
            s += mamdani_centroid(X1[i], X2[i], rules, rules.shape[0])
    return s

@njit(cache=True)
def check(X1, X2, rules):
    n = X1.shape[0] // L
    out, A, M = np.empty(L), np.empty(L), np.empty(L)
    OUTS, W = np.empty((4, L), dtype=np.int64), np.empty((4, L))
    bad = 0
    for b in range(n):
        mam4(X1[b*L:(b+1)*L], X2[b*L:(b+1)*L], rules, rules.shape[0], out, OUTS, W, A, M)
        for ln in range(L):
            r = mamdani_centroid(X1[b*L+ln], X2[b*L+ln], rules, rules.shape[0])
            if not (r == out[ln] or (r != r and out[ln] != out[ln])):
                bad += 1
    return bad


def main() -> None:
    rng = np.random.default_rng(0)
    grid = np.linspace(0.0, 1.0, 4096)
    cases = (("random", rng.uniform(-1.3, 1.3, 4096), rng.uniform(-1.3, 1.3, 4096)),
             ("smooth", 0.8 * np.sin(20.0 * grid), 0.6 * np.cos(13.0 * grid)))
    for name, X1, X2 in cases:
        for rules in (RULES7, RULES3):
            bad = check(X1, X2, rules)
            bench4(X1, X2, rules, 1)
            bench1(X1, X2, rules, 1)
            t = time.perf_counter()
            bench4(X1, X2, rules, 200)
            t4 = time.perf_counter() - t
            t = time.perf_counter()
            bench1(X1, X2, rules, 200)
            t1 = time.perf_counter() - t
            per = 1e9 / (200 * 4096)
            print(f"{name}, {rules.shape[0]} sets: mismatches {bad}; per call: lanes "
                  f"{t4 * per:.1f} ns, scalar kernel {t1 * per:.1f} ns")


if __name__ == "__main__":
    main()
