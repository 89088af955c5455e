// Lane engine: the closed loops of fohflc_gym.engine.run_batch, candidates in SIMD lanes.
//
// Every function here is a transcription of the numba kernel named in its comment, operation
// for operation and in the same order, on vectors of W candidates (GCC vector extensions: each
// lane is one IEEE double, so +, -, *, / per lane round exactly as the scalar code does). Built
// with -ffp-contract=off and without fast-math, so nothing is fused or reassociated; branches
// of the scalar code become selects (a lane takes the value its own branch would give) and
// the trigonometry is the scalar libm call per lane, the one numba calls. min(a, b) and
// max(a, b) are numba's: `b < a ? b : a` and `b > a ? b : a` (NaN keeps the first operand).
//
// Candidates are handed to lanes from a shared counter; a lane whose run ended (end of the
// episode, divergence, early stop) is refilled with the next candidate, so lanes run at their
// own step index k and read the time-only data (reference, disturbance, plant coefficients,
// tabulated by the numba engine's own time_data) at their own row.
//
// gcc, like numba's LLVM, fuses the cosine and sine of one argument into glibc's sincos, which
// shares their code. PROF_NOTRIG and PROF_NOFUZZY replace the libm calls and the fuzzy
// inferences by stand-ins: ablation builds for benchmarks/bench_backend.py, never the backend.

#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <thread>
#include <vector>

#ifndef W
#if defined(__AVX512F__)
#define W 8
#else
#define W 4
#endif
#endif

typedef double vd __attribute__((vector_size(W * 8)));
typedef long long vl __attribute__((vector_size(W * 8)));

namespace {

const int HYBRID = 1, PID = 2, MODEL = 3;
const int CONTINUOUS = 0;
// p layout (fohflc_gym.control.kernels)
const int P_LIMIT = 0, H_CROSS = 15, H_NSEC = 16, H_GAIN = 20, H_NSOS = 24, H_DSRC = 28;
const int M_INVDYN = 7, M_PLANT = 8, M_PAYLOAD = 21;
// time data row (fohflc_gym.engine.time_data): ref 0..5, disturbance 6, 7, plant 8..12, t 13
const int TD = 14, TD_DIST = 6, TD_PLANT = 8;
// deployment (fohflc_gym.deployment)
const int DEP_RATE_STEP = 0, DEP_RESOLUTION = 1, DEP_SD_ANGLE = 2, DEP_SD_RATE = 3,
          DEP_DELAY = 4, DEP_ACTIVE = 5, DEP_PREDICT = 6, DEP_VELOCITY = 7, DEP_VEL_POLE = 8,
          DEP_CONTROL_DT = 9, DEP_PRED_H = 10, DEP_PRED_NSUB = 11, DEP_MODEL = 12;
// plant layout (fohflc_gym.plant)
const int PM1 = 0, PM2 = 1, PL1 = 2, PL2 = 3, PLC1 = 4, PLC2 = 5, PI11 = 6, PI22 = 7, B11 = 8,
          B21 = 9, PG = 10, GON1 = 11, GON2 = 12;
const double THIRD = 1.0 / 3.0;

inline vd S(double x) { vd r; for (int l = 0; l < W; l++) r[l] = x; return r; }
inline vl SL(long long x) { vl r; for (int l = 0; l < W; l++) r[l] = x; return r; }
inline vd vmin(vd a, vd b) { return b < a ? b : a; }
inline vd vmax(vd a, vd b) { return b > a ? b : a; }
inline vd vabs(vd a) { return (vd)((vl)a & SL(0x7fffffffffffffffLL)); }
inline vl finite(vd a) { return vabs(a) <= S(1.79769313486231570815e308); }
inline vd sel(vl m, vd a, vd b) { return m ? a : b; }
inline vl seli(vl m, vl a, vl b) { return m ? a : b; }
inline vd tod(vl a) { return __builtin_convertvector(a, vd); }
inline bool any(vl m) { for (int l = 0; l < W; l++) if (m[l]) return true; return false; }
inline vd vclip(vd u, vd lim) { return vmin(vmax(u, -lim), lim); }  // kernels._clip

inline vd gather(const double* T, vl off, int f) {
    vd r;
    for (int l = 0; l < W; l++) r[l] = T[off[l] + f];
    return r;
}

struct Args {
    long long kind, timing, n, p_len, m_sec, m_sos, n7, n3, n_end, n_sub, n_noise, nthreads;
    long long nmax[4];   // slots per operator: max section (continuous) / sos (sampled) count
    const double *P, *SEC, *SOS;
    const long long *rules7, *rules3;
    const double *x0, *TA, *TH, *TE, *dep, *noise, *bound;
    double *out;
    double sim_dt, max_angle, max_rate, torque_limit, w1, w2;
    double *series_e, *series_tau;  // (n, n_t, 2) each; n_t = 0: nothing recorded
    long long n_t, stride;
};

// fuzzy._interval_moments
__attribute__((always_inline)) inline void interval_moments(vd wa, vd wb, vd& m0, vd& m1) {
    vd us = sel((wa >= 0.5) & (wb >= 0.5), S(0.5), sel(wa <= wb, wa, 1.0 - wb));
    vd p = vmin(us, 1.0 - wa);
    m0 = wa * p;
    m1 = 0.5 * wa * p * p;
    vd d2 = 0.5 * (us * us - p * p);
    vd d3 = (us * us * us - p * p * p) * THIRD;
    vl g = us > p;
    m0 = sel(g, m0 + ((us - p) - d2), m0);
    m1 = sel(g, m1 + (d2 - d3), m1);
    vd q = vmax(us, wb);
    vl h = q > us;
    m0 = sel(h, m0 + 0.5 * (q * q - us * us), m0);
    m1 = sel(h, m1 + (q * q * q - us * us * us) * THIRD, m1);
    m0 = m0 + wb * (1.0 - q);
    m1 = m1 + 0.5 * wb * (1.0 - q * q);
}

// fuzzy._level
inline vd level(vl k, vl o0, vd w0, vl o1, vd w1, vl o2, vd w2, vl o3, vd w3) {
    vd z = S(0.0);
    return vmax(vmax(vmax(z, sel(o0 == k, w0, z)), sel(o1 == k, w1, z)),
                vmax(sel(o2 == k, w2, z), sel(o3 == k, w3, z)));
}

// fuzzy.mamdani_centroid, lane by lane over the intervals the scalar kernel visits (k0 .. k1,
// in increasing order, those with a non-zero level): the r-th interval from each lane's own
// k0, r up to the widest lane's span, a mask for the rest. Two inferences at a time (they are
// independent), so the processor has two chains to overlap.
struct Centroid {
    vl nan, o0, o1, o2, o3, k0, k1;
    vd w0, w1, w2, w3, area, moment, wb;
    long long R;
    double h;

    __attribute__((always_inline)) inline void setup(vd x1, vd x2, const long long* rules,
                                                     long long n) {
        nan = (x1 != x1) | (x2 != x2);
        x1 = sel(nan, S(0.0), x1);  // any finite stand-in: the lane's result is NaN
        x2 = sel(nan, S(0.0), x2);
        long long m = n - 1;
        double md = (double)m;
        x1 = vmin(vmax(x1, S(-1.0)), S(1.0));
        x2 = vmin(vmax(x2, S(-1.0)), S(1.0));
        vd s1 = (x1 + 1.0) * 0.5 * md;
        vd s2 = (x2 + 1.0) * 0.5 * md;
        vl i = __builtin_convertvector(s1, vl);
        vl j = __builtin_convertvector(s2, vl);
        vl mm1 = SL(m - 1);
        i = seli(mm1 < i, mm1, i);
        j = seli(mm1 < j, mm1, j);
        vd t1 = s1 - tod(i);
        vd t2 = s2 - tod(j);
        vd u1 = 1.0 - t1;
        vd u2 = 1.0 - t2;
        for (int l = 0; l < W; l++) {
            const long long* r = rules + i[l] * n + j[l];
            o0[l] = r[0];
            o1[l] = r[1];
            o2[l] = r[n];
            o3[l] = r[n + 1];
        }
        w0 = vmin(u1, u2); w1 = vmin(u1, t2); w2 = vmin(t1, u2); w3 = vmin(t1, t2);
        vl lo = seli(o1 < o0, o1, o0), lo2 = seli(o3 < o2, o3, o2);
        lo = seli(lo2 < lo, lo2, lo);
        vl hi = seli(o1 > o0, o1, o0), hi2 = seli(o3 > o2, o3, o2);
        hi = seli(hi2 > hi, hi2, hi);
        k0 = lo - 1;
        k0 = seli(SL(0) > k0, SL(0), k0);
        k1 = seli(mm1 < hi, mm1, hi);
        h = 2.0 / md;
        area = S(0.0);
        moment = S(0.0);
        vl span = k1 - k0;
        R = 0;
        for (int l = 0; l < W; l++) R = span[l] > R ? span[l] : R;
        wb = level(k0, o0, w0, o1, w1, o2, w2, o3, w3);
    }

    __attribute__((always_inline)) inline void step(long long r) {
        vd wa = wb;
        vl kk = k0 + r;
        wb = level(kk + 1, o0, w0, o1, w1, o2, w2, o3, w3);
        vl act = (kk <= k1) & ((wa > 0.0) | (wb > 0.0));
        vd a0, a1;
        interval_moments(wa, wb, a0, a1);
        area = sel(act, area + a0, area);
        moment = sel(act, moment + ((-1.0 + tod(kk) * h) * a0 + h * a1), moment);
    }

    inline vd result() const {
        vd y = sel(area <= 0.0, S(0.0), moment / area);
        return sel(nan, S(__builtin_nan("")), y);
    }
};

inline void centroid2(vd xa1, vd xa2, vd xb1, vd xb2, const long long* rules, long long n,
                      vd& ya, vd& yb) {
#ifdef PROF_NOFUZZY
    ya = xa1 * 0.5 + xa2 * 0.25; yb = xb1 * 0.5 + xb2 * 0.25; return;
#endif
    Centroid a, b;
    a.setup(xa1, xa2, rules, n);
    b.setup(xb1, xb2, rules, n);
    long long R = a.R > b.R ? a.R : b.R;
    for (long long r = 0; r <= R; r++) {
        if (r <= a.R) a.step(r);
        if (r <= b.R) b.step(r);
    }
    ya = a.result();
    yb = b.result();
}

// One candidate's parameters, transposed into lanes.
struct Params {
    std::vector<vd> p;                 // P row entries used by the kernels
    vl cross;                          // hybrid: p[H_CROSS] != 0
    vl cnt[4];                         // sections per operator, this lane
    long long base[4];                 // first slot of each operator
    std::vector<vd> s0, s1, s2, s3, s4, s5;  // per slot: sec (b1, c = b0 - b1 p, p) or sos
};

// The four libm calls of one right-hand side, lane by lane in one loop: no vector is live
// across the calls, so none is spilled around each (every vector register is caller-saved).
inline void trig(vd q1, vd q2, vl act, vd& cq2, vd& sq2, vd& cq12, vd& cq1) {
    vd q12 = q1 + q2;
#ifdef PROF_NOTRIG
    cq2 = q2 * 0.5; sq2 = q2 * 0.25; cq12 = q12 * 0.5; cq1 = q1 * 0.5; (void)act;
#else
    double a[W], b[W], c[W], d[W];
    for (int l = 0; l < W; l++) {
        if (act[l]) {
            a[l] = std::cos(q2[l]);
            b[l] = std::sin(q2[l]);
            c[l] = std::cos(q12[l]);
            d[l] = std::cos(q1[l]);
        } else {
            a[l] = b[l] = c[l] = d[l] = 0.0;
        }
    }
    for (int l = 0; l < W; l++) { cq2[l] = a[l]; sq2[l] = b[l]; cq12[l] = c[l]; cq1[l] = d[l]; }
#endif
}

struct Trig {
    vd cq2, sq2, cq12, cq1;  // cos theta2, sin theta2, cos(theta1 + theta2), cos theta1
    Trig(vd q1, vd q2, vl act) { trig(q1, q2, act, cq2, sq2, cq12, cq1); }
};

// plant.accel_coefs from the hoisted coefficients of a time-data row and the state's Trig
inline void accel(const Trig& tr, vd qd1, vd qd2, vd tau1, vd tau2, const double* pp,
                  const vd* pc, vd& a1, vd& a2) {
    vd cq2 = tr.cq2, sq2 = tr.sq2, cq12 = tr.cq12, cq1 = tr.cq1;
    vd z22 = pc[0], hc = pc[1], z11_0 = pc[2], ga = pc[3], gb = pc[4];
    vd z12 = z22 + hc * cq2;
    vd z11 = z11_0 + 2.0 * z12 - z22;
    vd hh = hc * sq2;
    vd c1 = -hh * (2.0 * qd1 + qd2) * qd2, c2 = hh * qd1 * qd1;
    vd g2a = ga * cq12;
    vd g11 = gb * cq1 + g2a;
    vd g1 = pp[GON1] * g11, g2 = pp[GON2] * g2a;
    vd r1 = tau1 - c1 - pp[B11] * qd1 - g1;
    vd r2 = tau2 - c2 - pp[B21] * qd2 - g2;
    vd det = z11 * z22 - z12 * z12;
    a1 = (z22 * r1 - z12 * r2) / det;
    a2 = (z11 * r2 - z12 * r1) / det;
}

struct TimeRow {
    vd r[6], d[2], pc[5], t;
    void load(const double* T, vl off, bool model) {
        for (int f = 0; f < 4; f++) r[f] = gather(T, off, f);
        if (model) {  // the model-based laws also read ddtheta_ref and t
            r[4] = gather(T, off, 4);
            r[5] = gather(T, off, 5);
            t = gather(T, off, 13);
        }
        d[0] = gather(T, off, TD_DIST);
        d[1] = gather(T, off, TD_DIST + 1);
        for (int f = 0; f < 5; f++) pc[f] = gather(T, off, TD_PLANT + f);
    }
};

// payload.payload_at
inline double payload_at(double t, const double* tab) {
    long long k = (long long)tab[1];
    const double* times = tab + 2;
    const double* values = tab + 2 + k;
    if (t <= times[0] || k == 1) return values[0];
    if (t >= times[k - 1]) return values[k - 1];
    long long i = 0;
    while (t >= times[i + 1]) i++;
    if (tab[0] == 0.0) return values[i];
    double s = (t - times[i]) / (times[i + 1] - times[i]);
    return values[i] + s * (values[i + 1] - values[i]);
}

// plant.plant_coefs (numba's x ** 2 is x * x)
inline void plant_coefs(const double* p, double mo, double* pc) {
    pc[0] = p[PI22] + p[PM2] * (p[PLC2] * p[PLC2]) + mo * (p[PL2] * p[PL2]);
    pc[1] = p[PM2] * p[PL1] * p[PLC2] + mo * p[PL1] * p[PL2];
    pc[2] = p[PI11] + p[PM1] * (p[PLC1] * p[PLC1]) + (p[PM2] + mo) * (p[PL1] * p[PL1]);
    pc[3] = (p[PM2] * p[PLC2] + mo * p[PL2]) * p[PG];
    pc[4] = (p[PM1] * p[PLC1] + (p[PM2] + mo) * p[PL1]) * p[PG];
}

// kernels._model_torque on each lane's designer model; tr: the trig of (q1, q2)
inline void model_torque(const Args& a, const long long* cand, vl act, const std::vector<vd>& p,
                         const Trig& tr, vd w1, vd w2, vd e1, vd e2, vd de1, vd de2, vd dd1,
                         vd dd2, vd i1, vd i2, vd t, vd& u1, vd& u2) {
    vd pc[5], gon1, gon2, b11, b21;
    for (int l = 0; l < W; l++) {
        double c[5] = {0.0, 0.0, 0.0, 0.0, 0.0};
        const double* row = act[l] ? a.P + cand[l] * a.p_len : nullptr;
        if (row) plant_coefs(row + M_PLANT, payload_at(t[l], row + M_PAYLOAD), c);
        for (int f = 0; f < 5; f++) pc[f][l] = c[f];
    }
    gon1 = p[M_PLANT + GON1]; gon2 = p[M_PLANT + GON2];
    b11 = p[M_PLANT + B11]; b21 = p[M_PLANT + B21];
    vd v1 = p[1] * e1 + p[2] * i1 + p[3] * de1;
    vd v2 = p[4] * e2 + p[5] * i2 + p[6] * de2;
    vd a2g = pc[3] * tr.cq12;
    vd g11 = pc[4] * tr.cq1 + a2g;
    vd g1 = gon1 * g11, g2 = gon2 * a2g;
    // computed torque (p[M_INVDYN] != 0) or PD with gravity compensation, lane by lane
    vl inv = p[M_INVDYN] != 0.0;
    vd b1 = dd1 + v1, b2 = dd2 + v2;
    vd z22 = pc[0], z12 = z22 + pc[1] * tr.cq2;
    vd z11 = pc[2] + 2.0 * z12 - z22;
    vd h = pc[1] * tr.sq2;
    vd c1 = -h * (2.0 * w1 + w2) * w2, c2 = h * w1 * w1;
    vd ct1 = z11 * b1 + z12 * b2 + c1 + b11 * w1 + g1;
    vd ct2 = z12 * b1 + z22 * b2 + c2 + b21 * w2 + g2;
    vd lim = p[P_LIMIT];
    u1 = vclip(sel(inv, ct1, v1 + g1), lim);
    u2 = vclip(sel(inv, ct2, v2 + g2), lim);
}

// kernels._hybrid_torque
inline void hybrid_torque(const Args& a, const Params& P, vd e1, vd e2, vd d1, vd d2, vd y1,
                          vd y2, vd i1, vd i2, vd& u1, vd& u2) {
    const std::vector<vd>& p = P.p;
    vd tf1 = p[3] * y1 + p[4] * i1;
    vd tf2 = p[13] * y2 + p[14] * i2;
    vd ce1 = sel(P.cross, e2, e1), cd1 = sel(P.cross, d2, d1);
    vd ce2 = sel(P.cross, e1, e2), cd2 = sel(P.cross, d1, d2);
    vd f1, f2;
    centroid2(p[5] * ce1, p[6] * cd1, p[8] * ce2, p[9] * cd2, a.rules3, a.n3, f1, f2);
    vd c1 = p[7] * f1;
    vd c2 = p[10] * f2;
    vd lim = p[P_LIMIT];
    u1 = vclip(tf1 + c1, lim);
    u2 = vclip(tf2 + c2, lim);
}

// fractional.cascade_output_and_deriv over the operator's slots (a lane's own count masks;
// none needed when every running lane has all the slots, `full`)
inline vd cascade(vd u, const vd* x, const Params& P, int op, vd gain, vd* dx, long long nmax,
                  bool full) {
    vd v = u;
    long long b = P.base[op];
    if (full) {
        for (long long i = 0; i < nmax; i++) {
            vd b1 = P.s0[b + i], c = P.s1[b + i], p = P.s2[b + i];
            vd xi = x[i];
            dx[i] = v - p * xi;
            v = c * xi + b1 * v;
        }
        return gain * v;
    }
    for (long long i = 0; i < nmax; i++) {
        vl act = SL(i) < P.cnt[op];
        vd b1 = P.s0[b + i], c = P.s1[b + i], p = P.s2[b + i];
        vd xi = x[i];
        dx[i] = sel(act, v - p * xi, S(0.0));
        v = sel(act, c * xi + b1 * v, v);
    }
    return gain * v;
}

// fractional.sos_step (transposed direct form II), masked per lane (its count, and `on`)
// unless `full`
inline vd sos(vd u, vd* z, const Params& P, int op, long long nmax, bool full,
              vl on = SL(-1)) {
    vd v = u;
    long long b = P.base[op];
    for (long long i = 0; i < nmax; i++) {
        long long s = b + i;
        vd y = P.s0[s] * v + z[2 * i];
        vd z0 = P.s1[s] * v - P.s4[s] * y + z[2 * i + 1];
        vd z1 = P.s2[s] * v - P.s5[s] * y;
        if (full) {
            z[2 * i] = z0;
            z[2 * i + 1] = z1;
            v = y;
        } else {
            vl act = on & (SL(i) < P.cnt[op]);
            z[2 * i] = sel(act, z0, z[2 * i]);
            z[2 * i + 1] = sel(act, z1, z[2 * i + 1]);
            v = sel(act, y, v);
        }
    }
    return v;
}

// fractional._gl_step: a Grunwald-Letnikov block (row 0: w0, scale, N, -1, dt/2 or 0; then
// two weights a row), its state the last inputs as a shift register; lanes `on` update it
inline vd gl_step(vd u, vd* z, const Params& P, int op, long long nmax, vl on) {
    long long b = P.base[op];
    vl cnt = P.cnt[op];
    vd acc = P.s0[b] * u;
    for (long long r = 1; r < nmax; r++) {
        vl in = SL(r) < cnt;
        acc = sel(in, acc + (P.s0[b + r] * z[2 * r] + P.s1[b + r] * z[2 * r + 1]), acc);
    }
    for (long long r = nmax - 1; r > 1; r--) {
        vl in = on & (SL(r) < cnt);
        z[2 * r + 1] = sel(in, z[2 * r], z[2 * r + 1]);
        z[2 * r] = sel(in, z[2 * (r - 1) + 1], z[2 * r]);
    }
    if (nmax > 1) {
        vl in = on & (SL(1) < cnt);
        z[3] = sel(in, z[2], z[3]);
        z[2] = sel(in, u, z[2]);
    }
    vd v = P.s1[b] * acc;
    vl trap = P.s4[b] > 0.0;  // followed by dt/2 (1 + z^-1)/(1 - z^-1)
    vd y = z[0] + P.s4[b] * (v + z[1]);
    vl tw = on & trap;
    z[0] = sel(tw, y, z[0]);
    z[1] = sel(tw, v, z[1]);
    return sel(trap, y, v);
}

// fractional.sos_step: the sections, or a Grunwald-Letnikov block where its first row says so
inline vd op_step(vd u, vd* z, const Params& P, int op, long long nmax, bool full) {
    if (nmax == 0) return u;
    long long b = P.base[op];
    vl gl = (P.cnt[op] > 0) & (P.s3[b] < 0.0);
    if (!any(gl)) return sos(u, z, P, op, nmax, full);
    vd yg = gl_step(u, z, P, op, nmax, gl);
    vd ys = sos(u, z, P, op, nmax, false, ~gl);
    return sel(gl, yg, ys);
}

struct Engine {
    const Args& a;
    std::atomic<long long>& next;
    int n_ctrl;           // controller state slots (continuous) / z slot pairs (sampled)
    Params P;
    long long cand[W];
    vl k;                 // step index per lane
    vl run;               // lane holds a running candidate
    // accumulators
    vd iae1, iae2, pk1, pk2, effort, tv, up1, up2, ea1, ea2;
    std::vector<vd> X, XN, XS, K[4];
    // sampled
    std::vector<vd> Z;
    long long jj[W];
    std::vector<double> hist;  // W x (delay + 1) x 4
    std::vector<double> vfilt;  // W x 4: the encoder velocity filter's state
    std::vector<double> ring;   // W x delay x 2: the torques applied over the delay
    long long pn[W], pfirst[W], pk0[W];  // the predictor's periods, first ring row, start step
    long long m_hist;
    bool dep_active;
    int cap = W;          // lanes this engine fills
    bool full[4];         // every running lane has nmax sections in operator f

    Engine(const Args& a_, std::atomic<long long>& nx) : a(a_), next(nx) {
        for (int f = 0; f < 4; f++) P.base[f] = 0;
        long long tot = 0;
        for (int f = 0; f < 4; f++) { P.base[f] = tot; tot += a.nmax[f]; }
        n_ctrl = (int)tot;
        bool pidlike = a.kind == PID || a.kind == MODEL;  // two integrators of the errors
        if (pidlike && a.timing == CONTINUOUS) n_ctrl = 2;
        if (pidlike && a.timing != CONTINUOUS) {
            P.base[0] = 0; P.base[1] = 1; n_ctrl = 2;
        }
        int ns = 4 + n_ctrl;
        X.assign(ns, S(0.0)); XN = X; XS = X;
        for (int s = 0; s < 4; s++) K[s] = X;
        P.p.assign(a.p_len, S(0.0));
        int nslot = n_ctrl > 0 ? n_ctrl : 1;
        P.s0.assign(nslot, S(0.0)); P.s1 = P.s0; P.s2 = P.s0; P.s3 = P.s0; P.s4 = P.s0;
        P.s5 = P.s0;
        for (int f = 0; f < 4; f++) P.cnt[f] = SL(0);
        P.cross = SL(0);
        Z.assign(2 * nslot, S(0.0));
        m_hist = (long long)a.dep[DEP_DELAY] + 1;
        hist.assign((size_t)W * m_hist * 4, 0.0);
        vfilt.assign((size_t)W * 4, 0.0);
        ring.assign((size_t)W * 2 * (m_hist > 1 ? m_hist - 1 : 1), 0.0);
        for (int l = 0; l < W; l++) pn[l] = pfirst[l] = pk0[l] = 0;
        dep_active = a.dep[DEP_ACTIVE] > 0.0;
        k = SL(0);
        run = SL(0);
        for (int l = 0; l < W; l++) { cand[l] = -1; jj[l] = 0; }
        iae1 = iae2 = pk1 = pk2 = effort = tv = up1 = up2 = ea1 = ea2 = S(0.0);
    }

    // Put candidate c into lane l (its parameters, zero states, the start of a run).
    void load(int l, long long c) {
        cand[l] = c;
        const double* p = a.P + c * a.p_len;
        for (long long f = 0; f < a.p_len; f++) P.p[f][l] = p[f];
        for (size_t s = 0; s < X.size(); s++) X[s][l] = 0.0;
        for (int f = 0; f < 4; f++) X[f][l] = a.x0[f];
        for (size_t s = 0; s < Z.size(); s++) Z[s][l] = 0.0;
        iae1[l] = iae2[l] = pk1[l] = pk2[l] = effort[l] = tv[l] = up1[l] = up2[l] = 0.0;
        k[l] = 0;
        jj[l] = 0;
        run[l] = -1;
        if (a.kind == HYBRID) {
            P.cross[l] = p[H_CROSS] != 0.0 ? -1 : 0;
            bool cont = a.timing == CONTINUOUS;
            long long s = 0;
            for (int op = 0; op < 4; op++) {
                long long m = (long long)(cont ? p[H_NSEC + op] : p[H_NSOS + op]);
                P.cnt[op][l] = m;
                for (long long i = 0; i < a.nmax[op]; i++) {
                    long long slot = P.base[op] + i;
                    if (i < m) {
                        if (cont) {
                            const double* r = a.SEC + (c * a.m_sec + s + i) * 3;
                            P.s0[slot][l] = r[0];
                            P.s1[slot][l] = r[1] - r[0] * r[2];
                            P.s2[slot][l] = r[2];
                        } else {
                            const double* r = a.SOS + (c * a.m_sos + s + i) * 6;
                            P.s0[slot][l] = r[0]; P.s1[slot][l] = r[1]; P.s2[slot][l] = r[2];
                            P.s3[slot][l] = r[3]; P.s4[slot][l] = r[4]; P.s5[slot][l] = r[5];
                        }
                    } else {
                        P.s0[slot][l] = P.s1[slot][l] = P.s2[slot][l] = P.s3[slot][l] = 0.0;
                        P.s4[slot][l] = P.s5[slot][l] = 0.0;
                    }
                }
                s += m;
            }
        } else if ((a.kind == PID || a.kind == MODEL) && a.timing != CONTINUOUS) {
            for (int op = 0; op < 2; op++) {
                const double* r = a.SOS + (c * a.m_sos + op) * 6;
                P.cnt[op][l] = 1;
                P.s0[op][l] = r[0]; P.s1[op][l] = r[1]; P.s2[op][l] = r[2];
                P.s4[op][l] = r[4]; P.s5[op][l] = r[5];
            }
        }
        // the run's first error (time data at t = 0)
        ea1[l] = a.TA[0] - X[0][l];
        ea2[l] = a.TA[1] - X[1][l];
        if (a.timing != CONTINUOUS) { ea1[l] = 0.0; ea2[l] = 0.0; }
    }

    // engine._record for lane l at step k
    void record(int l, long long k, double e1, double e2, double u1, double u2) {
        if (a.n_t > 0 && k % a.stride == 0) {
            long long j = k / a.stride;
            if (j < a.n_t) {
                double* e = a.series_e + (cand[l] * a.n_t + j) * 2;
                double* t = a.series_tau + (cand[l] * a.n_t + j) * 2;
                e[0] = e1; e[1] = e2; t[0] = u1; t[1] = u2;
            }
        }
    }

    void finish(int l, double div, double stopped) {
        double* o = a.out + cand[l] * 9;
        o[0] = iae1[l]; o[1] = iae2[l]; o[2] = pk1[l]; o[3] = pk2[l]; o[4] = div;
        o[5] = (double)k[l] * a.sim_dt; o[6] = stopped; o[7] = effort[l]; o[8] = tv[l];
        run[l] = 0;
        cand[l] = -1;
        // a benign state for the idle lane
        for (size_t s = 0; s < X.size(); s++) X[s][l] = 0.0;
        for (size_t s = 0; s < Z.size(); s++) Z[s][l] = 0.0;
        k[l] = 0;
    }

    // Fill idle lanes; false when every lane is idle and no candidate is left.
    bool refill() {
        bool any_run = false;
        for (int l = 0; l < cap; l++) {
            if (!run[l]) {
                long long c = next.fetch_add(1);
                if (c < a.n) {
                    load(l, c);
                    if (a.n_end <= 0) { finish(l, 0.0, 0.0); continue; }
                }
            }
            if (run[l]) any_run = true;
        }
        for (int f = 0; f < 4; f++) {
            full[f] = true;
            for (int l = 0; l < W; l++)
                if (run[l] && P.cnt[f][l] != a.nmax[f]) full[f] = false;
        }
        return any_run;
    }

    // engine.system_deriv_td with the continuous controller of this kind
    void rhs_cont(const std::vector<vd>& x, const TimeRow& td, std::vector<vd>& dx, vl act,
                  vd& u1, vd& u2) {
        vd c1, c2;
        const std::vector<vd>& p = P.p;
        vd e1 = td.r[0] - x[0], e2 = td.r[1] - x[1];
        vd de1 = td.r[2] - x[2], de2 = td.r[3] - x[3];
        if (a.kind == HYBRID) {
            const vd* xc = x.data() + 4;
            vd* dc = dx.data() + 4;
            vd d1 = de1, d2 = de2;
            vl dsrc = p[H_DSRC] != 0.0;  // the derivative slots filter de, not e
            vd s1 = sel(dsrc, de1, e1), s2 = sel(dsrc, de2, e2);
            if (a.nmax[0] > 0)
                d1 = sel(P.cnt[0] > 0,
                         cascade(s1, xc + P.base[0], P, 0, p[H_GAIN], dc + P.base[0], a.nmax[0],
                                 full[0]),
                         de1);
            if (a.nmax[1] > 0)
                d2 = sel(P.cnt[1] > 0,
                         cascade(s2, xc + P.base[1], P, 1, p[H_GAIN + 1], dc + P.base[1],
                                 a.nmax[1], full[1]),
                         de2);
            vd y1, y2;
            centroid2(p[1] * e1, p[2] * d1, p[11] * e2, p[12] * d2, a.rules7, a.n7, y1, y2);
            vd i1 = cascade(y1, xc + P.base[2], P, 2, p[H_GAIN + 2], dc + P.base[2], a.nmax[2],
                            full[2]);
            vd i2 = cascade(y2, xc + P.base[3], P, 3, p[H_GAIN + 3], dc + P.base[3], a.nmax[3],
                            full[3]);
            hybrid_torque(a, P, e1, e2, d1, d2, y1, y2, i1, i2, c1, c2);
        } else if (a.kind == PID) {
            dx[4] = e1;
            dx[5] = e2;
            vd lim = p[P_LIMIT];
            c1 = vclip(p[1] * e1 + p[2] * x[4] + p[3] * de1, lim);
            c2 = vclip(p[4] * e2 + p[5] * x[5] + p[6] * de2, lim);
        }
        // the libm calls of this state, shared by the plant and a model-based law (the same
        // arguments give the same values)
        Trig tr(x[0], x[1], act);
        if (a.kind == MODEL) {
            dx[4] = e1;
            dx[5] = e2;
            model_torque(a, cand, act, p, tr, x[2], x[3], e1, e2, de1, de2, td.r[4], td.r[5],
                         x[4], x[5], td.t, c1, c2);
        }
        u1 = 0.0 + c1;  // the held torque (0 in continuous timing) plus the controller's
        u2 = 0.0 + c2;
        vd a1, a2;
        accel(tr, x[2], x[3], u1 + td.d[0], u2 + td.d[1], plant_, td.pc, a1, a2);
        dx[0] = x[2];
        dx[1] = x[3];
        dx[2] = a1;
        dx[3] = a2;
    }

    const double* plant_ = nullptr;

    // engine.is_diverged over the first ns states
    vl diverged(const std::vector<vd>& x, size_t ns) {
        vl bad = SL(0);
        for (size_t i = 0; i < ns; i++) bad |= ~finite(x[i]);
        vd ma = S(a.max_angle), mr = S(a.max_rate);
        return bad | (vabs(x[0]) > ma) | (vabs(x[1]) > ma) | (vabs(x[2]) > mr) |
               (vabs(x[3]) > mr);
    }

    // engine.rk4_step_td; u1, u2 from the first stage
    void rk4(bool ctrl, vd tau1, vd tau2, const TimeRow& t0, const TimeRow& th,
             const TimeRow& t1, vl act, vd& u1, vd& u2) {
        size_t n = ctrl ? X.size() : 4;
        double dt = a.sim_dt, h2 = 0.5 * dt;
        for (int st = 0; st < 4; st++) {
            const std::vector<vd>* src = &X;
            if (st > 0) {
                double c = st == 3 ? dt : h2;
                const std::vector<vd>& kp = K[st - 1];
                for (size_t i = 0; i < n; i++) XS[i] = X[i] + c * kp[i];
                src = &XS;
            }
            const TimeRow& td = st == 0 ? t0 : (st == 3 ? t1 : th);
            vd a1, a2;
            if (ctrl) {
                rhs_cont(*src, td, K[st], act, a1, a2);
            } else {  // the plant under the held torque (ctrl_kind 0)
                const std::vector<vd>& x = *src;
                vd b1, b2;
                accel(Trig(x[0], x[1], act), x[2], x[3], tau1 + td.d[0], tau2 + td.d[1], plant_,
                      td.pc, b1, b2);
                K[st][0] = x[2];
                K[st][1] = x[3];
                K[st][2] = b1;
                K[st][3] = b2;
                a1 = tau1;
                a2 = tau2;
            }
            if (st == 0) { u1 = a1; u2 = a2; }
        }
        double h6 = dt / 6.0;
        for (size_t i = 0; i < n; i++)
            XN[i] = X[i] + h6 * (K[0][i] + 2.0 * (K[1][i] + K[2][i]) + K[3][i]);
    }

    // engine.run_continuous, one step of every running lane
    void step_continuous() {
        double dt = a.sim_dt;
        vl act = run;
        vl off = k * SL(TD);
        TimeRow t0, th, t1;
        bool model = a.kind == MODEL;
        t0.load(a.TA, off, model);
        th.load(a.TH, off, model);
        t1.load(a.TE, off, model);
        vd u1, u2;
        rk4(true, S(0.0), S(0.0), t0, th, t1, act, u1, u2);
        if (a.n_t > 0)
            for (int l = 0; l < W; l++)
                if (act[l]) record(l, k[l], ea1[l], ea2[l], u1[l], u2[l]);
        pk1 = sel(act, vmax(pk1, vabs(u1)), pk1);
        pk2 = sel(act, vmax(pk2, vabs(u2)), pk2);
        effort = sel(act, effort + (u1 * u1 + u2 * u2) * dt, effort);
        tv = sel(act, tv + (vabs(u1 - up1) + vabs(u2 - up2)), tv);
        up1 = sel(act, u1, up1);
        up2 = sel(act, u2, up2);
        vl div = act & (diverged(XN, XN.size()) | ~finite(u1) | ~finite(u2));
        vl cont = act & ~div;
        for (size_t i = 0; i < X.size(); i++) X[i] = sel(cont, XN[i], X[i]);
        k = seli(cont, k + 1, k);
        vl off1 = k * SL(TD);
        vd eb1 = gather(a.TA, off1, 0) - X[0], eb2 = gather(a.TA, off1, 1) - X[1];
        iae1 = sel(cont, iae1 + 0.5 * dt * (vabs(ea1) + vabs(eb1)), iae1);
        iae2 = sel(cont, iae2 + 0.5 * dt * (vabs(ea2) + vabs(eb2)), iae2);
        ea1 = sel(cont, eb1, ea1);
        ea2 = sel(cont, eb2, ea2);
        vd bound;
        for (int l = 0; l < W; l++) bound[l] = cand[l] >= 0 ? a.bound[cand[l]] : 0.0;
        vl stop = cont & (iae1 * a.w1 + iae2 * a.w2 > bound);
        vl end = cont & ~stop & (k >= SL(a.n_end));
        for (int l = 0; l < W; l++) {
            if (div[l]) finish(l, 1.0, 0.0);
            else if (stop[l]) finish(l, 0.0, 1.0);
            else if (end[l]) {
                record(l, k[l], ea1[l], ea2[l], u1[l], u2[l]);
                finish(l, 0.0, 0.0);
            }
        }
    }

    // engine.measure for lane l (obs: e1 e2 de1 de2 q1 q2 w1 w2 as in the observation row)
    void measure(int l, double* obs, const double* ref) {
        double q1 = obs[4], q2 = obs[5], w1 = obs[6], w2 = obs[7];
        double res = a.dep[DEP_RESOLUTION];
        if (res > 0.0) {
            q1 = res * std::floor(q1 / res + 0.5);
            q2 = res * std::floor(q2 / res + 0.5);
        }
        if (a.dep[DEP_SD_ANGLE] > 0.0 || a.dep[DEP_SD_RATE] > 0.0) {
            long long j = jj[l];
            double n0 = 0.0, n1 = 0.0, n2 = 0.0, n3 = 0.0;
            if (a.n_noise > 0) {
                const double* nz = a.noise + j * 4;
                n0 = nz[0]; n1 = nz[1]; n2 = nz[2]; n3 = nz[3];
            }
            q1 += a.dep[DEP_SD_ANGLE] * n0;
            q2 += a.dep[DEP_SD_ANGLE] * n1;
            w1 += a.dep[DEP_SD_RATE] * n2;
            w2 += a.dep[DEP_SD_RATE] * n3;
        }
        if (a.dep[DEP_VELOCITY] != 0.0) {  // the rates from the encoder, low-passed
            double* v = vfilt.data() + (size_t)l * 4;  // previous angles, previous rates
            if (jj[l] == 0) { v[0] = q1; v[1] = q2; v[2] = 0.0; v[3] = 0.0; }
            double pole = a.dep[DEP_VEL_POLE], T = a.dep[DEP_CONTROL_DT];
            w1 = pole * v[2] + (1.0 - pole) * ((q1 - v[0]) / T);
            w2 = pole * v[3] + (1.0 - pole) * ((q2 - v[1]) / T);
            v[0] = q1; v[1] = q2; v[2] = w1; v[3] = w2;
        }
        long long m = m_hist, j = jj[l];
        double* hb = hist.data() + (size_t)l * m * 4;
        long long first = j == 0 ? 0 : j % m;
        long long last = j == 0 ? m : first + 1;
        for (long long r = first; r < last; r++) {
            hb[r * 4] = q1; hb[r * 4 + 1] = q2; hb[r * 4 + 2] = w1; hb[r * 4 + 3] = w2;
        }
        long long r = (j + 1) % m;
        obs[4] = hb[r * 4]; obs[5] = hb[r * 4 + 1]; obs[6] = hb[r * 4 + 2]; obs[7] = hb[r * 4 + 3];
        pn[l] = 0;
        if (a.dep[DEP_PREDICT] != 0.0) {
            long long d = m - 1;
            long long n = j < d ? j : d;
            if (n > 0) {  // the torque applied at sample j - 1 joins the ring
                double* rg = ring.data() + (size_t)l * 2 * d;
                rg[((j - 1) % d) * 2] = up1[l];
                rg[((j - 1) % d) * 2 + 1] = up2[l];
                pn[l] = n;
                pfirst[l] = (j - n) % d;
                pk0[l] = (j - n) * (long long)a.dep[DEP_PRED_NSUB];
            }
        }
        (void)ref;
    }

    // engine.predict for the lanes with pn > 0: their measured state o[4..7] advanced by pn
    // control periods on the designer's model under the torques of their ring, RK4 at
    // dep[DEP_PRED_H] on the grid k * h, the operations of engine.predict in their order
    void predict(vd* o) {
        long long nmax = 0;
        for (int l = 0; l < W; l++) nmax = pn[l] > nmax ? pn[l] : nmax;
        if (nmax == 0) return;
        const double* plant = a.dep + DEP_MODEL;
        const double* pay = a.dep + DEP_MODEL + 13;
        double h = a.dep[DEP_PRED_H], h2 = 0.5 * h, h6 = h / 6.0;
        long long n_sub = (long long)a.dep[DEP_PRED_NSUB], d = m_hist - 1;
        vd x[4], xs[4], kk[4][4];
        for (int q = 0; q < 4; q++) x[q] = o[4 + q];
        long long k[W];
        for (int l = 0; l < W; l++) k[l] = pk0[l];
        vd pc[5], pch[5], pce[5];
        auto coefs = [&](vd* out, const double* tl, vl on) {
            for (int l = 0; l < W; l++) {
                double c[5] = {0.0, 0.0, 0.0, 0.0, 0.0};
                if (on[l]) plant_coefs(plant, payload_at(tl[l], pay), c);
                for (int f = 0; f < 5; f++) out[f][l] = c[f];
            }
        };
        for (long long i = 0; i < nmax; i++) {
            vl on;
            vd u1, u2;
            double tl[W];
            for (int l = 0; l < W; l++) {
                on[l] = i < pn[l] ? -1 : 0;
                double v1 = 0.0, v2 = 0.0;
                if (on[l]) {
                    const double* rg = ring.data() + (size_t)l * 2 * d;
                    long long r = (pfirst[l] + i) % d;
                    v1 = rg[r * 2];
                    v2 = rg[r * 2 + 1];
                }
                u1[l] = v1 + 0.0;  // the designer's disturbance: zero, added as the plant's
                u2[l] = v2 + 0.0;
                tl[l] = (double)k[l] * h;
            }
            coefs(pc, tl, on);
            for (long long sub = 0; sub < n_sub; sub++) {
                double th[W], te[W];
                for (int l = 0; l < W; l++) {
                    double t = (double)k[l] * h;
                    th[l] = t + 0.5 * h;
                    te[l] = t + h;
                }
                coefs(pch, th, on);
                coefs(pce, te, on);
                const vd* pcs[4] = {pc, pch, pch, pce};
                for (int st = 0; st < 4; st++) {
                    const vd* src = x;
                    if (st > 0) {
                        double c = st == 3 ? h : h2;
                        for (int q = 0; q < 4; q++) xs[q] = x[q] + c * kk[st - 1][q];
                        src = xs;
                    }
                    vd a1, a2;
                    accel(Trig(src[0], src[1], on), src[2], src[3], u1, u2, plant, pcs[st], a1,
                          a2);
                    kk[st][0] = src[2];
                    kk[st][1] = src[3];
                    kk[st][2] = a1;
                    kk[st][3] = a2;
                }
                for (int q = 0; q < 4; q++) {
                    vd xn = x[q] + h6 * (kk[0][q] + 2.0 * (kk[1][q] + kk[2][q]) + kk[3][q]);
                    x[q] = sel(on, xn, x[q]);
                }
                vl same;
                double tn[W];
                for (int l = 0; l < W; l++) {
                    if (on[l]) k[l] += 1;
                    tn[l] = (double)k[l] * h;
                    same[l] = tn[l] == te[l] ? -1 : 0;
                }
                vd pcn[5];
                coefs(pcn, tn, on & ~same);
                for (int f = 0; f < 5; f++) pc[f] = sel(same, pce[f], sel(on, pcn[f], pc[f]));
            }
        }
        for (int q = 0; q < 4; q++) o[4 + q] = x[q];
    }

    // engine.run_sampled, one control sample of every running lane
    void step_sampled() {
        double dt = a.sim_dt;
        vl act = run;
        vl off = k * SL(TD);
        vd r[4];
        for (int f = 0; f < 4; f++) r[f] = gather(a.TA, off, f);
        vd o[8];
        for (int f = 0; f < 4; f++) { o[f] = r[f] - X[f]; o[4 + f] = X[f]; }
        vd te1 = o[0], te2 = o[1];  // the true errors, for the series
        if (dep_active) {
            for (int l = 0; l < W; l++) {
                if (!act[l]) continue;
                double ob[8], rf[4];
                for (int f = 0; f < 8; f++) ob[f] = o[f][l];
                for (int f = 0; f < 4; f++) rf[f] = r[f][l];
                measure(l, ob, rf);
                for (int f = 0; f < 8; f++) o[f][l] = ob[f];
            }
            if (a.dep[DEP_PREDICT] != 0.0) {
                for (int l = 0; l < W; l++) if (!act[l]) pn[l] = 0;
                predict(o);
            }
            // the errors from the measured (or predicted) angles and rates
            for (int f = 0; f < 4; f++) o[f] = sel(act, r[f] - o[4 + f], o[f]);
        }
        vd u1, u2;
        const std::vector<vd>& p = P.p;
        if (a.kind == HYBRID) {
            vd d1 = o[2], d2 = o[3];
            vl dsrc = p[H_DSRC] != 0.0;  // the derivative slots filter de, not e
            vd s1 = sel(dsrc, o[2], o[0]), s2 = sel(dsrc, o[3], o[1]);
            if (a.nmax[0] > 0)
                d1 = sel(P.cnt[0] > 0,
                         op_step(s1, Z.data() + 2 * P.base[0], P, 0, a.nmax[0], full[0]),
                         o[2]);
            if (a.nmax[1] > 0)
                d2 = sel(P.cnt[1] > 0,
                         op_step(s2, Z.data() + 2 * P.base[1], P, 1, a.nmax[1], full[1]),
                         o[3]);
            vd y1, y2;
            centroid2(p[1] * o[0], p[2] * d1, p[11] * o[1], p[12] * d2, a.rules7, a.n7, y1, y2);
            vd i1 = op_step(y1, Z.data() + 2 * P.base[2], P, 2, a.nmax[2], full[2]);
            vd i2 = op_step(y2, Z.data() + 2 * P.base[3], P, 3, a.nmax[3], full[3]);
            hybrid_torque(a, P, o[0], o[1], d1, d2, y1, y2, i1, i2, u1, u2);
        } else if (a.kind == MODEL) {
            vd i1 = sos(o[0], Z.data(), P, 0, 1, true);
            vd i2 = sos(o[1], Z.data() + 2, P, 1, 1, true);
            vd dd1 = gather(a.TA, off, 4), dd2 = gather(a.TA, off, 5), t = gather(a.TA, off, 13);
            Trig tr(o[4], o[5], act);  // of the measured angles
            model_torque(a, cand, act, p, tr, o[6], o[7], o[0], o[1], o[2], o[3], dd1, dd2, i1,
                         i2, t, u1, u2);
        } else {
            vd i1 = sos(o[0], Z.data(), P, 0, 1, true);
            vd i2 = sos(o[1], Z.data() + 2, P, 1, 1, true);
            vd lim = p[P_LIMIT];
            u1 = vclip(p[1] * o[0] + p[2] * i1 + p[3] * o[2], lim);
            u2 = vclip(p[4] * o[1] + p[5] * i2 + p[6] * o[3], lim);
        }
        vl bad = act & (~finite(u1) | ~finite(u2));
        for (int l = 0; l < W; l++) if (bad[l]) finish(l, 1.0, 0.0);
        act = act & ~bad;
        // engine.actuate
        vd p1 = up1, p2 = up2;
        vd tl = S(a.torque_limit);
        u1 = vmin(vmax(u1, -tl), tl);
        u2 = vmin(vmax(u2, -tl), tl);
        double step = a.dep[DEP_RATE_STEP];
        if (step < INFINITY) {
            vd sv = S(step);
            u1 = up1 + vmin(vmax(u1 - up1, -sv), sv);
            u2 = up2 + vmin(vmax(u2 - up2, -sv), sv);
        }
        up1 = sel(act, u1, up1);
        up2 = sel(act, u2, up2);
        tv = sel(act, tv + (vabs(u1 - p1) + vabs(u2 - p2)), tv);
        for (int l = 0; l < W; l++) if (act[l]) jj[l]++;
        if (a.n_t > 0)
            for (int l = 0; l < W; l++)
                if (act[l]) record(l, k[l], te1[l], te2[l], u1[l], u2[l]);
        pk1 = sel(act, vmax(pk1, vabs(u1)), pk1);
        pk2 = sel(act, vmax(pk2, vabs(u2)), pk2);
        vl k0 = k;
        // engine.advance_held
        vd s1 = S(0.0), s2 = S(0.0);
        vl stopk = k + SL(a.n_sub);
        stopk = seli(SL(a.n_end) < stopk, SL(a.n_end), stopk);
        vd ta1 = vabs(r[0] - X[0]), ta2 = vabs(r[1] - X[1]);
        vl div = SL(0);
        vl go = act;
        for (long long s = 0; s < a.n_sub; s++) {
            go = go & (k < stopk);
            if (!any(go)) break;
            vl offk = k * SL(TD);
            TimeRow t0, th, t1;
            t0.load(a.TA, offk, false);  // only the disturbance and plant rows are read
            th.load(a.TH, offk, false);
            t1.load(a.TE, offk, false);
            vd v1, v2;
            rk4(false, u1, u2, t0, th, t1, go, v1, v2);
            vl dv = go & diverged(XN, 4);
            div |= dv;
            go = go & ~dv;
            k = seli(go, k + 1, k);
            for (int i = 0; i < 4; i++) X[i] = sel(go, XN[i], X[i]);
            vl off1 = k * SL(TD);
            vd tb1 = vabs(gather(a.TA, off1, 0) - X[0]);
            vd tb2 = vabs(gather(a.TA, off1, 1) - X[1]);
            s1 = sel(go, s1 + 0.5 * dt * (ta1 + tb1), s1);
            s2 = sel(go, s2 + 0.5 * dt * (ta2 + tb2), s2);
            ta1 = sel(go, tb1, ta1);
            ta2 = sel(go, tb2, ta2);
        }
        effort = sel(act, effort + (u1 * u1 + u2 * u2) * (tod(k - k0) * dt), effort);
        iae1 = sel(act, iae1 + s1, iae1);
        iae2 = sel(act, iae2 + s2, iae2);
        vd bound;
        for (int l = 0; l < W; l++) bound[l] = cand[l] >= 0 ? a.bound[cand[l]] : 0.0;
        vl stop = act & ~div & (iae1 * a.w1 + iae2 * a.w2 > bound);
        vl end = act & ~div & ~stop & (k >= SL(a.n_end));
        for (int l = 0; l < W; l++) {
            if (div[l]) finish(l, 1.0, 0.0);
            else if (stop[l]) finish(l, 0.0, 1.0);
            else if (end[l]) {
                const double* row = a.TA + k[l] * TD;  // observe at the end
                record(l, k[l], row[0] - X[0][l], row[1] - X[1][l], u1[l], u2[l]);
                finish(l, 0.0, 0.0);
            }
        }
    }

    void work(const double* plant) {
        plant_ = plant;
        while (refill()) {
            if (a.timing == CONTINUOUS) step_continuous();
            else step_sampled();
        }
    }
};

}  // namespace

extern "C" {

int fohflc_lanes_width(void) { return W; }

int fohflc_lanes_run(const Args* a, const double* plant) {
    std::atomic<long long> next(0);
    long long nt = a->nthreads < 1 ? 1 : a->nthreads;
    long long groups = (a->n + W - 1) / W;
    if (nt > groups) nt = groups;
    // Runs of equal length (no early-stop bounds; divergence aside) are spread evenly: 25 on
    // two threads of 8 lanes run as 7 + 7 and 7 + 4, not 8 + 8 and 8 + 1, since a vector step
    // costs much the same however many of its lanes are busy (only the libm calls are per
    // lane). With bounds, runs end at any
    // step and every lane is refilled as it frees.
    bool bounded = false;
    for (long long i = 0; i < a->n; i++) bounded |= a->bound[i] < INFINITY;
    long long rounds = (a->n + nt * W - 1) / (nt * W);
    int cap = bounded ? W : (int)((a->n + nt * rounds - 1) / (nt * rounds));
    std::vector<std::thread> th;
    for (long long t = 1; t < nt; t++)
        th.emplace_back([a, plant, &next, cap]() {
            Engine e(*a, next);
            e.cap = cap;
            e.work(plant);
        });
    Engine e(*a, next);
    e.cap = cap;
    e.work(plant);
    for (auto& t : th) t.join();
    return 0;
}

}
