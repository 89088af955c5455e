"""Tests of fohflc_gym.fuzzy: rule tables, exact centroid vs references, properties, errors."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fohflc_gym.fuzzy import (
    BACKENDS,
    CFOFLC_LABELS,
    CFOFLC_RULES,
    FOFLC_LABELS,
    FOFLC_RULES,
    MamdaniFLC,
    centroid_range,
    grid_centroid,
    mamdani_centroid,
    mamdani_centroid_batch,
    membership,
    plot_membership,
    plot_surface,
    rules_from_labels,
    validate_rules,
)

# Paper Table 2, spelled out exactly as printed: header row = error (input 1), each following
# row = one set of the fractional rate of change of error (input 2).
PAPER_TABLE_2 = """
Error NL NM NS ZO PS PM PL
NL    NL NL NL NL NM NS ZO
NM    NL NL NL NM NS ZO PS
NS    NL NL NM NS ZO PS PM
ZO    NL NM NS ZO PS PM PL
PS    NM NS ZO PS PM PL PL
PM    NS ZO PS PM PL PL PL
PL    ZO PS PM PL PL PL PL
"""
PAPER_TABLE_3 = """
Error NL ZE PL
NL    NL NL ZE
ZE    NL ZE PL
PL    ZE PL PL
"""

RULE_BASES = {"FOFLC": FOFLC_RULES, "CFOFLC": CFOFLC_RULES}


def _parse_paper_table(text: str) -> tuple[list[str], dict[tuple[str, str], str]]:
    """-> (labels, {(error label, rate label): output label})."""
    lines = [ln.split() for ln in text.strip().splitlines()]
    err_labels = lines[0][1:]
    out = {}
    for row in lines[1:]:
        rate_label, entries = row[0], row[1:]
        assert len(entries) == len(err_labels)
        for err_label, o in zip(err_labels, entries, strict=True):
            out[(err_label, rate_label)] = o
    return err_labels, out


@pytest.fixture(scope="module", params=sorted(RULE_BASES))
def rules(request):
    return RULE_BASES[request.param]


@pytest.fixture(scope="module")
def exact(rules):
    return MamdaniFLC(rules)


@pytest.fixture(scope="module")
def skf(rules):
    return MamdaniFLC(rules, backend="skfuzzy", n_points=2401)


def _breakpoints(n_sets: int) -> tuple[np.ndarray, np.ndarray]:
    """All pairs of input peaks, midpoints and saturating values."""
    pts = np.concatenate([np.linspace(-1.0, 1.0, 2 * (n_sets - 1) + 1), [-1.5, 1.5]])
    a, b = np.meshgrid(pts, pts, indexing="ij")
    return a.ravel(), b.ravel()


# ------------------------------------------------------------------------------ rule tables


@pytest.mark.parametrize(
    ("table", "labels", "rules"),
    [(PAPER_TABLE_2, FOFLC_LABELS, FOFLC_RULES), (PAPER_TABLE_3, CFOFLC_LABELS, CFOFLC_RULES)],
)
def test_rule_tables_match_paper(table, labels, rules):
    err_labels, entries = _parse_paper_table(table)
    assert tuple(err_labels) == labels
    assert rules.shape == (len(labels), len(labels))
    assert rules.dtype == np.int64 and rules.flags.c_contiguous
    for (e, r), o in entries.items():
        assert labels[rules[labels.index(e), labels.index(r)]] == o, (e, r)


def test_rule_tables_closed_forms_and_readonly():
    i, j = np.indices((7, 7))
    np.testing.assert_array_equal(FOFLC_RULES, np.clip(i + j - 3, 0, 6))
    i, j = np.indices((3, 3))
    np.testing.assert_array_equal(CFOFLC_RULES, np.clip(i + j - 1, 0, 2))
    for r in (FOFLC_RULES, CFOFLC_RULES):
        np.testing.assert_array_equal(r, r.T)
        assert not r.flags.writeable
        with pytest.raises(ValueError):
            r[0, 0] = 1


def test_rules_from_labels():
    table = [["NL", "ZE"], ["ZE", "PL"]]
    np.testing.assert_array_equal(rules_from_labels(table, CFOFLC_LABELS), [[0, 1], [1, 2]])
    with pytest.raises(ValueError, match="'XX'"):
        rules_from_labels([["NL", "XX"], ["ZE", "PL"]], CFOFLC_LABELS)
    with pytest.raises(ValueError, match="table"):
        rules_from_labels([["NL", "ZE"], ["ZE"]], CFOFLC_LABELS)


# ------------------------------------------------------------------- exact vs references


def test_exact_vs_skfuzzy_on_grid_inputs(rules, exact, skf):
    # Inputs on the 2401-point grid put every breakpoint of the aggregated set (clip points,
    # crossings) on skfuzzy's universe, so its piecewise-linear centroid is exact too.
    n = rules.shape[0]
    rng = np.random.default_rng(1)
    x = np.round(rng.uniform(-1.0, 1.0, (2, 200)) * 1200.0) / 1200.0
    b1, b2 = _breakpoints(n)
    x1 = np.concatenate([x[0], b1])
    x2 = np.concatenate([x[1], b2])
    gap = np.abs(exact(x1, x2) - skf(x1, x2)).max()
    assert gap <= 1e-9, gap  # measured ~1e-13


def test_exact_vs_skfuzzy_off_grid_inputs(rules, exact, skf):
    # Off-grid inputs: skfuzzy inserts the clip points of each term into its universe but not
    # the point where one set's clip level meets the neighbour's edge, so that kink is cut by
    # a chord: an O(dx^2 / h) error. Measured here: 5.8e-7 (7 sets), 3.1e-7 (3 sets); over
    # 6000 uniform points: 7.1e-7 and 3.5e-7.
    rng = np.random.default_rng(2)
    x1, x2 = rng.uniform(-1.0, 1.0, (2, 200))
    gap = np.abs(exact(x1, x2) - skf(x1, x2)).max()
    assert gap <= 1e-6, gap


def test_exact_vs_skfuzzy_worst_case_mid_cell(rules, exact, skf):
    # Inputs half-way between grid points put the unresolved kink mid-cell, the worst case:
    # the gap reaches 1.06e-6 (7 sets, at the first appended point) and 3.9e-7 (3 sets), so
    # 1e-6 is not a bound over all inputs; the gap is skfuzzy's sampling error (next test).
    rng = np.random.default_rng(8)
    x1, x2 = (np.floor(rng.uniform(-1.0, 1.0, (2, 200)) * 1200.0) + 0.5) / 1200.0
    x1 = np.append(x1, [-0.00375, -0.000416666667])
    x2 = np.append(x2, [0.99458333, 0.987916667])
    gap = np.abs(exact(x1, x2) - skf(x1, x2)).max()
    assert gap <= 1.5e-6, gap


def test_skfuzzy_gap_shrinks_quadratically_with_grid(rules, exact):
    # Confirms the off-grid gap is skfuzzy's sampling, not a modelling difference: the max
    # gap over 60 points drops by 17-18x (seed 7) when dx shrinks 4x; an O(dx) error: 4x.
    rng = np.random.default_rng(7)
    x1, x2 = rng.uniform(-1.0, 1.0, (2, 60))
    ref = exact(x1, x2)
    coarse = np.abs(MamdaniFLC(rules, "skfuzzy", n_points=601)(x1, x2) - ref).max()
    fine = np.abs(MamdaniFLC(rules, "skfuzzy", n_points=2401)(x1, x2) - ref).max()
    assert fine < coarse / 8.0


def test_skfuzzy_array_path_equals_scalar_compute(rules, skf):
    x1 = np.array([-0.71, 0.05, 0.42])
    x2 = np.array([0.33, -0.9, 0.61])
    vec = skf(x1, x2)
    sim = skf.skfuzzy_simulation()
    for a, b, v in zip(x1, x2, vec, strict=True):
        sim.input["x1"] = float(a)
        sim.input["x2"] = float(b)
        sim.compute()
        assert sim.output["y"] == v


def test_exact_vs_fine_grid(rules, exact):
    rng = np.random.default_rng(3)
    x1, x2 = rng.uniform(-1.1, 1.1, (2, 150))
    b1, b2 = _breakpoints(rules.shape[0])
    x1 = np.concatenate([x1, b1[::3]])
    x2 = np.concatenate([x2, b2[::3]])
    ref = grid_centroid(x1, x2, rules, n_points=200001)
    np.testing.assert_allclose(exact(x1, x2), ref, rtol=0, atol=1e-8)  # measured ~2e-10


def test_grid_backend_matches_function(rules):
    x1 = np.array([0.1, -0.4])
    x2 = np.array([0.5, 0.2])
    flc = MamdaniFLC(rules, backend="grid", n_points=801)
    np.testing.assert_array_equal(flc(x1, x2), grid_centroid(x1, x2, rules, 801))


def test_known_values():
    f7 = MamdaniFLC(FOFLC_RULES)
    f3 = MamdaniFLC(CFOFLC_RULES)
    # Fully fired end sets (half triangles): centroid at 1/3 of their width from the end.
    assert f7(-1.0, -1.0) == pytest.approx(-1.0 + 1.0 / 9.0, abs=1e-15)
    assert f3(1.0, 1.0) == pytest.approx(2.0 / 3.0, abs=1e-15)
    # At an interior peak only one rule fires fully: symmetric triangle -> its peak.
    assert f7(1.0 / 3.0, 0.0) == pytest.approx(1.0 / 3.0, abs=1e-15)
    assert f7(0.0, 0.0) == pytest.approx(0.0, abs=1e-15)
    # C-FOFLC at (0.5, 0): ZE and PL clipped at 0.5 each -> hand-integrated centroid.
    # mu = 0.5 on [-0.5, 1] plus the rising ramp from 0 at -1 to 0.5 at -0.5.
    area = 0.5 * 1.5 + 0.5 * 0.5 * 0.5
    moment = 0.5 * (1.0 - 0.25) / 2.0 + 0.5 * 0.5 * 0.5 * (-1.0 + 2.0 / 3.0 * 0.5)
    assert f3(0.5, 0.0) == pytest.approx(moment / area, abs=1e-15)


def test_membership_partition_of_unity():
    x = np.linspace(-1.3, 1.3, 1001)
    for n in (3, 7):
        m = membership(x, n)
        assert m.shape == (1001, n)
        np.testing.assert_allclose(m.sum(axis=-1), 1.0, atol=1e-14)
        assert ((m > 0).sum(axis=-1) <= 2).all()


# ------------------------------------------------------------------------------- properties

unit = st.floats(-1.0, 1.0, allow_nan=False)
wide = st.floats(-5.0, 5.0, allow_nan=False)
PROPS = settings(max_examples=300, deadline=None, database=None)


@pytest.mark.parametrize("name", sorted(RULE_BASES))
@PROPS
@given(a=wide, b=wide)
def test_odd_symmetry(name, a, b):
    f = MamdaniFLC(RULE_BASES[name])
    assert f(-a, -b) == pytest.approx(-f(a, b), abs=1e-12)


@pytest.mark.parametrize("name", sorted(RULE_BASES))
@PROPS
@given(a=wide, b=wide)
def test_output_within_end_set_centroids(name, a, b):
    rules = RULE_BASES[name]
    lo, hi = centroid_range(rules.shape[0])
    y = MamdaniFLC(rules)(a, b)
    assert lo - 1e-12 <= y <= hi + 1e-12


@pytest.mark.parametrize("name", sorted(RULE_BASES))
@PROPS
@given(a=st.floats(-1e6, 1e6, allow_nan=False), b=st.floats(-1e6, 1e6, allow_nan=False))
def test_saturation(name, a, b):
    f = MamdaniFLC(RULE_BASES[name])
    assert f(a, b) == f(float(np.clip(a, -1, 1)), float(np.clip(b, -1, 1)))


def test_saturation_infinities():
    f = MamdaniFLC(FOFLC_RULES)
    assert f(np.inf, -np.inf) == f(1.0, -1.0)
    assert np.isnan(f(np.nan, 0.0)) and np.isnan(f(0.0, np.nan))


@pytest.mark.parametrize("name", sorted(RULE_BASES))
@PROPS
@given(i=st.integers(0, 6), j=st.integers(0, 6), di=st.integers(0, 6), dj=st.integers(0, 6))
def test_monotone_on_peak_lattice(name, i, j, di, dj):
    # Where each input sits on a peak one rule fires fully and the output is that set's
    # centroid, so the monotone rule table makes the output monotone on this lattice.
    rules = RULE_BASES[name]
    m = rules.shape[0] - 1
    c = np.linspace(-1.0, 1.0, m + 1)
    i, j = min(i, m), min(j, m)
    i2, j2 = min(i + di, m), min(j + dj, m)
    f = MamdaniFLC(rules)
    assert f(c[i2], c[j]) >= f(c[i], c[j]) - 1e-15
    assert f(c[i], c[j2]) >= f(c[i], c[j]) - 1e-15


# Largest decrease max_{a<a'} f(a, b) - f(a', b), measured on a 4001 x 4001 grid: 0.0905
# (3 sets, e.g. f(-0.5, -0.865) > f(-0.135, -0.865)) and 0.0302 (7 sets).
MAX_DECREASE = {"CFOFLC": 0.095, "FOFLC": 0.032}


@pytest.mark.parametrize("name", sorted(RULE_BASES))
@PROPS
@given(a=unit, a2=unit, b=unit, first=st.booleans())
def test_monotone_up_to_known_min_max_dips(name, a, a2, b, first):
    # Min-max Mamdani with max aggregation is NOT monotone between peaks: an output set named
    # by two adjacent rules gets the level max(mu_i(x), mu_{i+1}(x)), which dips to 0.5 halfway
    # between the peaks (see test_min_max_dip_is_real). The size of the dips is bounded.
    a, a2 = min(a, a2), max(a, a2)
    f = MamdaniFLC(RULE_BASES[name])
    lo, hi = (f(a, b), f(a2, b)) if first else (f(b, a), f(b, a2))
    assert hi >= lo - MAX_DECREASE[name]


@pytest.mark.parametrize("backend", ["exact", "skfuzzy", "grid"])
def test_min_max_dip_is_real(backend):
    # The same decrease in every implementation: a property of min-max inference, not a bug.
    f3 = MamdaniFLC(CFOFLC_RULES, backend=backend)
    y = f3(np.array([-0.5, -0.135]), np.array([-0.865, -0.865]))
    assert y[0] - y[1] == pytest.approx(0.0905243, abs=1e-5)


# ---------------------------------------------------------------------------- API & errors


def test_broadcasting_shapes(exact):
    assert isinstance(exact(0.2, -0.3), float)
    assert np.ndim(exact(np.float64(0.2), np.array(-0.3))) == 0
    a = np.linspace(-1, 1, 5)
    assert exact(a, 0.1).shape == (5,)
    out = exact(a[:, None], a[None, :3])
    assert out.shape == (5, 3) and out.dtype == np.float64
    np.testing.assert_array_equal(out[2, 1], exact(float(a[2]), float(a[1])))
    assert exact(np.zeros((2, 3, 4)), np.zeros(4)).shape == (2, 3, 4)
    assert exact(np.zeros((0, 3)), 0.0).shape == (0, 3)
    assert exact([0.1, 0.2], [0.3, 0.4]).shape == (2,)
    ro = np.linspace(-1, 1, 4)
    ro.setflags(write=False)
    np.testing.assert_array_equal(exact(ro, ro[::-1]), [exact(float(p), float(q))
                                                      for p, q in zip(ro, ro[::-1], strict=True)])
    with pytest.raises(ValueError, match="x1"):
        exact(np.zeros(3), np.zeros(4))
    with pytest.raises(ValueError, match="x1"):
        exact("abc", 0.0)


def test_backends_broadcast_alike(rules):
    a = np.linspace(-1, 1, 3)[:, None]
    b = np.array([-0.2, 0.4])
    ref = MamdaniFLC(rules)(a, b)
    for backend in ("skfuzzy", "grid"):
        y = MamdaniFLC(rules, backend=backend)(a, b)
        assert y.shape == (3, 2)
        np.testing.assert_allclose(y, ref, atol=2e-6)
    assert np.ndim(MamdaniFLC(rules, backend="skfuzzy")(0.1, 0.2)) == 0


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros((7, 6), dtype=np.int64),
        np.zeros((1, 1), dtype=np.int64),
        np.zeros(7, dtype=np.int64),
        np.full((3, 3), 3),
        np.full((3, 3), -1),
        np.zeros((3, 3)),
        np.zeros((3, 3), dtype=bool),
    ],
)
def test_bad_rules_raise(bad):
    with pytest.raises(ValueError, match="rules"):
        MamdaniFLC(bad)


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="backend") as err:
        MamdaniFLC(FOFLC_RULES, backend="matlab")
    assert all(b in str(err.value) for b in BACKENDS)
    with pytest.raises(ValueError, match="n_points"):
        MamdaniFLC(FOFLC_RULES, backend="grid", n_points=2)
    with pytest.raises(ValueError, match="labels"):
        MamdaniFLC(FOFLC_RULES, labels=("A", "B"))
    with pytest.raises(ValueError, match="skfuzzy"):
        MamdaniFLC(FOFLC_RULES).skfuzzy_simulation()


def test_rules_property_and_generic_size():
    f = MamdaniFLC(np.clip(np.add.outer(np.arange(5), np.arange(5)) - 2, 0, 4))
    assert f.n_sets == 5 and f.labels == ("S0", "S1", "S2", "S3", "S4")
    assert not f.rules.flags.writeable
    assert f(-1.0, -1.0) == pytest.approx(-1.0 + 0.5 / 3.0)
    np.testing.assert_allclose(f(np.array([0.3]), np.array([-0.7])),
                               grid_centroid([0.3], [-0.7], f.rules, 200001), atol=1e-8)


# ------------------------------------------------------------------------------ njit usage


def test_kernel_callable_from_njit_and_batch():
    rules, n = MamdaniFLC(FOFLC_RULES).kernel_args
    assert rules.dtype == np.int64 and rules.flags.c_contiguous and n.dtype == np.int64

    @numba.njit
    def total(x1, x2, rules, n):
        s = 0.0
        for k in range(x1.size):
            s += mamdani_centroid(x1[k], x2[k], rules, n)
        return s

    rng = np.random.default_rng(4)
    x1, x2 = rng.uniform(-1.2, 1.2, (2, 64))
    out = np.empty(64)
    mamdani_centroid_batch(x1, x2, rules, n, out)
    assert total(x1, x2, rules, n) == pytest.approx(out.sum(), abs=1e-12)
    assert out[3] == mamdani_centroid(x1[3], x2[3], validate_rules(FOFLC_RULES), 7)


# ----------------------------------------------------------------------------------- plots


def test_plot_helpers():
    mpl = pytest.importorskip("matplotlib")
    mpl.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure()
    ax = fig.add_subplot(1, 2, 1)
    assert len(plot_membership(ax, 7, FOFLC_LABELS)) == 7
    ax3 = fig.add_subplot(1, 2, 2, projection="3d")
    surf = plot_surface(ax3, MamdaniFLC(CFOFLC_RULES), n=11)
    assert surf is not None
    with pytest.raises(ValueError, match="labels"):
        plot_membership(ax, 3, FOFLC_LABELS)
