"""Grunwald-Letnikov discretisation of the fractional operators (short memory)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import short_scenario

from agents import FOHFLC
from fohflc_gym.control.options import OperatorOptions
from fohflc_gym.evaluate import evaluate
from fohflc_gym.fractional import FractionalOperator, _sosfilt, gl_weights


def run(op, u, dt, memory):
    blk = op.gl_block(dt, memory)
    return _sosfilt(np.ascontiguousarray(u, dtype=float), blk, np.zeros((blk.shape[0], 2)))


CASES = [  # operator, input, closed form of its fractional derivative / integral at t
    (("derivative", 0.5, "exact-dc"), lambda t: t, lambda t, c: t ** (1 - c) / math.gamma(2 - c)),
    (("derivative", 0.3, "exact-dc"), lambda t: t ** 2,
     lambda t, c: 2 * t ** (2 - c) / math.gamma(3 - c)),
    (("integral", 0.4, "plain"), lambda t: t, lambda t, c: t ** (1 + c) / math.gamma(2 + c)),
    (("integral", 0.4, "exact-dc"), lambda t: t, lambda t, c: t ** (1 + c) / math.gamma(2 + c)),
]


@pytest.mark.parametrize("spec,f,exact", CASES, ids=["D0.5 t", "D0.3 t^2", "I0.4 t", "I0.4 dc"])
def test_full_memory_converges_to_the_closed_form_at_first_order(spec, f, exact):
    kind, order, integral = spec
    op = FractionalOperator(kind, order, integral=integral)
    errs = []
    for dt in (1e-2, 1e-3):
        t = np.arange(0.0, 1.0 + dt / 2, dt)
        y = run(op, f(t), dt, 2.0)  # memory longer than the run: the full GL sum
        errs.append(abs(y[-1] / exact(1.0, op.order) - 1))
    assert errs[1] < 5e-4 and errs[0] / errs[1] == pytest.approx(10, rel=0.1)  # O(dt)


def test_short_memory_drops_exactly_the_old_inputs():
    dt, memory, c = 1e-3, 0.05, 0.6
    op = FractionalOperator("derivative", c)
    u = np.sin(np.arange(300) * dt * 7.0) + 0.1
    y = run(op, u, dt, memory)
    n = round(memory / dt)
    w = gl_weights(c, n)
    for k in (0, 10, n, n + 1, 299):
        j = np.arange(min(k, n) + 1)
        want = dt ** -c * np.sum(w[j] * u[k - j])
        assert y[k] == pytest.approx(want, rel=1e-12, abs=1e-12)
    assert op.gl_block(dt, memory).shape == (1 + (n + 1) // 2, 6)


def test_weights_by_hand():
    # (-1)^j binom(0.5, j): 1, -0.5, -0.125, -0.0625
    np.testing.assert_allclose(gl_weights(0.5, 3), [1, -0.5, -0.125, -0.0625], rtol=1e-15)
    # alpha = 1: the backward difference
    np.testing.assert_array_equal(gl_weights(1.0, 3), [1, -1, 0, 0])


def test_closed_loop_with_gl():
    sc = short_scenario(0.3)
    tustin = evaluate(FOHFLC(control_dt=1e-3), sc, timing="sampled", control_dt=1e-3)
    gl = OperatorOptions(fo_discretization="grunwald-letnikov", gl_memory=0.2)
    ctrl = FOHFLC(control_dt=1e-3, options=gl)
    res = evaluate(ctrl, sc, timing="sampled", control_dt=1e-3)
    assert not res.diverged and res.cof != tustin.cof
    # the same order of magnitude: two realisations of one controller
    assert 0.2 < res.cof / tustin.cof < 5
    assert res.config["options"]["fo_discretization"] == "grunwald-letnikov"
    # the memory converges: 0.2 s and 1 s give nearly the same loop (measured 0.4 %)
    longer = evaluate(FOHFLC(control_dt=1e-3, options=OperatorOptions(
        fo_discretization="grunwald-letnikov", gl_memory=1.0)), sc, timing="sampled",
        control_dt=1e-3)
    assert longer.cof == pytest.approx(res.cof, rel=0.01)
    with pytest.raises(ValueError, match="is a sampled realisation"):
        evaluate(ctrl, sc)


@pytest.mark.parametrize("kw,match", [
    ({"fo_discretization": "euler"}, "fo_discretization must be one of"),
    ({"gl_memory": 0.0}, "gl_memory must be a finite number > 0"),
    ({"gl_memory": math.inf}, "gl_memory must be a finite number > 0"),
])
def test_bad_options(kw, match):
    with pytest.raises(ValueError, match=match):
        OperatorOptions(**kw)
    with pytest.raises(ValueError, match="gl_memory must be a finite number >= the sample"):
        FractionalOperator("derivative", 0.5).gl_block(1e-2, 1e-3)


def test_default_options_describe_as_before():
    assert "fo_discretization" not in OperatorOptions().to_dict()
    assert OperatorOptions(fo_discretization="grunwald-letnikov").to_dict()["gl_memory"] == 1.0


def test_the_old_spelling_is_an_alias_that_warns():
    """Public names spell -ize (``minimize``, ``randomize``): ``fo_discretization``; the
    old ``fo_discretisation`` still works, with a FutureWarning, and records of either
    spelling are read."""
    new = OperatorOptions(fo_discretization="grunwald-letnikov", gl_memory=0.2)
    with pytest.warns(FutureWarning, match="now spelled fo_discretization"):
        old = OperatorOptions(fo_discretisation="grunwald-letnikov", gl_memory=0.2)
    assert old == new
    with pytest.warns(FutureWarning, match="now spelled fo_discretization"):
        assert new.fo_discretisation == "grunwald-letnikov"
    assert OperatorOptions.from_dict({"fo_discretisation": "grunwald-letnikov",
                                      "gl_memory": 0.2}) == new
    assert OperatorOptions.from_dict(new.to_dict()) == new
    with pytest.raises(ValueError, match="not both"), pytest.warns(FutureWarning):
        OperatorOptions(fo_discretization="grunwald-letnikov",
                        fo_discretisation="tustin-oustaloup")
