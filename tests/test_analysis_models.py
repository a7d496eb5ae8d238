"""Scaling forms (Eqs. 11/35, 18/36, 47): analytic Jacobians against finite differences."""

import numpy as np
import pytest
from bagnold_analysis.scaling.models import (
    CorrectionsModel,
    LeadingModel,
    LogModel,
    corrections_form,
    leading_form,
)

RNG = np.random.default_rng(0)
PHI = RNG.uniform(0.838, 0.846, 40)
RATE = 10 ** RNG.uniform(-7.5, -4, 40)

THETAS = {
    "leading": (LeadingModel(), [0.842, 0.4, 0.3, -1.0, 3.0, -1.0, -0.5, 0.4, 0.1]),
    "corrections": (
        CorrectionsModel(),
        [0.842, 0.4, 0.3, 0.45, -1.0, 3.0, -1.0, -0.5, 0.4, 5.0, 1.0, -0.3, 0.2],
    ),
    "log": (LogModel(), [0.842, 0.4, 0.3, 0.2, -0.3, -1.0, 3.0, -1.0, -0.5, 0.4, 0.1]),
}


@pytest.mark.parametrize("kind", list(THETAS))
def test_jacobian_matches_central_differences(kind):
    model, theta = THETAS[kind]
    theta = np.array(theta)
    ln_r = np.log(RATE)
    J = model.jacobian(theta, PHI, ln_r)
    assert J.shape == (PHI.size, len(model.names))
    for k in range(theta.size):
        h = 1e-6 * max(1.0, abs(theta[k])) if k else 1e-8  # phi_J enters divided by rate^(1/z nu)
        tp, tm = theta.copy(), theta.copy()
        tp[k] += h
        tm[k] -= h
        fd = (model.value(tp, PHI, ln_r) - model.value(tm, PHI, ln_r)) / (2 * h)
        # truncation error ~h^2 (rtol); round-off ~1e-16 |O| / h per point (atol, with margin)
        roundoff = 1e-14 * np.abs(model.value(theta, PHI, ln_r)) / h
        assert np.all(np.abs(J[:, k] - fd) <= 1e-5 * np.abs(fd) + roundoff), model.names[k]


def test_model_values_match_the_plain_functions():
    model, theta = THETAS["corrections"]
    th = np.array(theta)
    v = model.value(th, PHI, np.log(RATE))
    ref = corrections_form(PHI, RATE, *th[:4], th[4:9], th[9:])
    np.testing.assert_allclose(v, ref, rtol=1e-12)


def test_corrections_reduce_to_leading_when_b0_is_zero():
    a = [-1.0, 3.0, -1.0, -0.5, 0.4]
    lead = leading_form(PHI, RATE, 0.842, 0.4, 0.3, a)
    corr = corrections_form(PHI, RATE, 0.842, 0.4, 0.3, 0.5, a, [0.0, 1.0, 2.0, 3.0])
    np.testing.assert_allclose(corr, lead, rtol=1e-14)


def test_rate_exponent_at_phi_J_is_q():
    """Eq. (12): at phi = phi_J the leading form is rate^q f1(0)."""
    r = np.array([1e-6, 1e-5])
    v = leading_form(np.full(2, 0.842), r, 0.842, 0.37, 0.3, [0.2, 1.0])
    assert np.log(v[1] / v[0]) / np.log(10) == pytest.approx(0.37, rel=1e-12)


@pytest.mark.parametrize("seed", [1, 2])
def test_log_model_recovers_log_corrected_data(seed):
    """App. B: data made with the logarithmic form Eq. (47) (c1, c2 known) are fitted back within
    3 quoted errors, with all exponents free and with q, 1/z nu fixed as in Figs. 20, 21."""
    from bagnold_analysis import fit_scaling
    from bagnold_analysis.validation.synthetic import TruthParameters, synthetic_table

    truth = TruthParameters()
    t = synthetic_table(kind="log", seed=seed)
    free = fit_scaling(t, "p", "log", rate_max=1e-4, x_max=0.4)
    assert free.converged and free.acceptable, free.message
    for k in ("phi_J", "q", "inv_znu", "c1", "c2"):
        assert abs(free.value(k) - getattr(truth, k)) < 3 * free.error(k), k
    assert free.value("c1") > 3 * free.error("c1")  # the log correction is resolved, not zero
    held = fit_scaling(t, "p", "log", rate_max=1e-4, x_max=0.4,
                       fixed={"q": truth.q, "inv_znu": truth.inv_znu})  # fmt: skip
    assert held.converged
    for k in ("phi_J", "c1", "c2"):
        assert abs(held.value(k) - getattr(truth, k)) < 3 * held.error(k), k


def test_f2_prior_penalises_the_exponent_of_f2_only():
    """b_n prior_x^n / W for n >= 1, nothing on b_0, the a_n or the critical parameters; its
    Jacobian is exact (the prior is linear)."""
    theta = np.array(THETAS["corrections"][1])
    assert CorrectionsModel().prior(theta) is None  # off by default: the paper's least squares
    m = CorrectionsModel(prior_width=2.0, prior_x=0.3)
    r, J = m.prior(theta)
    names = m.names
    b = [theta[names.index(f"b{n}")] for n in (1, 2, 3)]
    np.testing.assert_allclose(r, [b[0] * 0.3 / 2, b[1] * 0.09 / 2, b[2] * 0.027 / 2])
    assert J.shape == (3, len(names))
    for k, name in enumerate(names):
        tp = theta.copy()
        tp[k] += 1.0
        np.testing.assert_allclose(m.prior(tp)[0] - r, J[:, k], atol=1e-15, err_msg=name)
    np.testing.assert_allclose(J @ theta, r, rtol=1e-15)  # linear, as lm_fit relies on
    touched = {names[k] for k in np.flatnonzero(np.any(J != 0, axis=0))}
    assert touched == {"b1", "b2", "b3"}
