"""Scaling forms of Vagberg, Olsson & Teitel, PRE 93, 052902 (2016), as pure numpy functions.

All take the packing fraction ``phi`` (dimensionless) and the shear strain rate ``rate``
(units of 1/tau_e) and return an observable O (p or sigma, units k_e/d_s^2). The scaling variable
is x = (phi - phi_J) / rate^(1/z nu) (Eq. 17).

Each model class exposes its parameter ``names``, ``value(theta, phi, ln_rate)`` and the analytic
``jacobian(theta, phi, ln_rate)`` (d value / d theta, shape (n_points, n_params)) that the
Levenberg-Marquardt fits use.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import AnalysisError

_EXP_CLIP = 700.0  # exp(700) ~ 1e304: far outside any physical stress, still finite in float64


def _poly(x: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """sum_n coef[n] x^n by Horner's rule (in place: the fits call it ~1e6 times a scan)."""
    out = np.full_like(x, coef[-1], dtype=float)
    for c in coef[-2::-1]:
        out *= x
        out += c
    return out


def _vander(x: np.ndarray, n: int) -> np.ndarray:
    """Columns x^0 .. x^(n-1), as np.vander(x, n, increasing=True) bit for bit, without its
    argument handling."""
    out = np.empty((x.size, n))
    out[:, 0] = 1.0
    if n > 1:
        out[:, 1] = x
        for k in range(2, n):
            np.multiply(out[:, k - 1], x, out=out[:, k])
    return out


def _dpoly(x: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """d/dx sum_n coef[n] x^n."""
    if len(coef) < 2:
        return np.zeros_like(x)
    return _poly(x, coef[1:] * np.arange(1, len(coef)))


def _tail(b: np.ndarray) -> np.ndarray:
    """(0, b_1, b_2, ...): the exponent polynomial of f2 in Eq. (36), b_0 its prefactor."""
    t = np.array(b, float)
    t[0] = 0.0
    return t


def _exp(z: np.ndarray) -> np.ndarray:
    """exp of z clipped to +-_EXP_CLIP (two ufuncs: np.clip's wrapper costs twice as much)."""
    return np.exp(np.minimum(np.maximum(z, -_EXP_CLIP), _EXP_CLIP))


def scaling_variable(phi, rate, phi_J: float, inv_znu: float) -> np.ndarray:
    """x = (phi - phi_J) / rate^(1/z nu), Eq. (17)."""
    return (np.asarray(phi, float) - phi_J) * np.asarray(rate, float) ** (-inv_znu)


def f1_exp_poly(x, a) -> np.ndarray:
    """f1(x) = exp(sum_n a_n x^n), Eqs. (35) and (36)."""
    return _exp(_poly(np.asarray(x, float), np.asarray(a, float)))


def f2_exp_poly(x, b) -> np.ndarray:
    """f2(x) = b_0 exp(sum_{n>=1} b_n x^n), Eq. (36); b_0 may be negative."""
    b = np.asarray(b, float)
    tail = _tail(b)
    return b[0] * _exp(_poly(np.asarray(x, float), tail))


def leading_form(phi, rate, phi_J, q, inv_znu, a) -> np.ndarray:
    """O = rate^q f1(x), Eq. (11) with f1 of Eq. (35)."""
    x = scaling_variable(phi, rate, phi_J, inv_znu)
    return np.asarray(rate, float) ** q * f1_exp_poly(x, a)


def corrections_form(phi, rate, phi_J, q, inv_znu, omega_z, a, b) -> np.ndarray:
    """O = rate^q [f1(x) + rate^(omega/z) f2(x)], Eq. (18) with f1, f2 of Eq. (36)."""
    rate = np.asarray(rate, float)
    x = scaling_variable(phi, rate, phi_J, inv_znu)
    return rate**q * (f1_exp_poly(x, a) + rate**omega_z * f2_exp_poly(x, b))


def log_form(phi, rate, phi_J, q, inv_znu, c1, c2, a) -> np.ndarray:
    """O = rate^q |ln rate|^c1 f(x), x = (phi - phi_J)/(rate^(1/z nu) |ln rate|^c2), Eq. (47).

    f is the exponential polynomial of Eq. (35). Requires rate < 1.
    """
    rate = np.asarray(rate, float)
    L = np.abs(np.log(rate))
    x = (np.asarray(phi, float) - phi_J) * rate ** (-inv_znu) * L ** (-c2)
    return rate**q * L**c1 * f1_exp_poly(x, a)


@dataclass(frozen=True)
class LeadingModel:
    """Eq. (11)/(35): theta = (phi_J, q, inv_znu, a_0..a_order)."""

    order: int = 5
    key: str = "leading"

    @property
    def names(self) -> tuple[str, ...]:
        return ("phi_J", "q", "inv_znu") + tuple(f"a{n}" for n in range(self.order + 1))

    def value(self, theta, phi, ln_r):
        phi_J, q, s = theta[:3]
        x = (phi - phi_J) * np.exp(-s * ln_r)
        return _exp(q * ln_r + _poly(x, theta[3:]))

    def jacobian(self, theta, phi, ln_r):
        phi_J, q, s = theta[:3]
        g = np.exp(-s * ln_r)
        x = (phi - phi_J) * g
        O = _exp(q * ln_r + _poly(x, theta[3:]))
        dP = _dpoly(x, theta[3:])
        J = np.empty((phi.size, len(theta)))
        J[:, 0] = -O * dP * g
        J[:, 1] = O * ln_r
        J[:, 2] = -O * dP * x * ln_r
        J[:, 3:] = O[:, None] * _vander(x, self.order + 1)
        return J


@dataclass(frozen=True)
class CorrectionsModel:
    """Eq. (18)/(36): theta = (phi_J, q, inv_znu, omega_z, a_0..a_order1, b_0..b_order2)."""

    order1: int = 4
    order2: int = 3
    key: str = "corrections"
    #: Gaussian prior on the exponent of f2: b_n prior_x^n ~ N(0, prior_width^2), n >= 1 (None: off)
    prior_width: float | None = None
    prior_x: float = 1.0

    @property
    def names(self) -> tuple[str, ...]:
        return (
            ("phi_J", "q", "inv_znu", "omega_z")
            + tuple(f"a{n}" for n in range(self.order1 + 1))
            + tuple(f"b{n}" for n in range(self.order2 + 1))
        )

    def _split(self, theta):
        na = self.order1 + 1
        return theta[:4], theta[4 : 4 + na], theta[4 + na :]

    def value(self, theta, phi, ln_r):
        (phi_J, q, s, w), a, b = self._split(theta)
        x = (phi - phi_J) * np.exp(-s * ln_r)
        tail = _tail(b)
        F1 = _exp(q * ln_r + _poly(x, a))
        F2 = b[0] * _exp((q + w) * ln_r + _poly(x, tail))
        return F1 + F2

    def jacobian(self, theta, phi, ln_r):
        (phi_J, q, s, w), a, b = self._split(theta)
        g = np.exp(-s * ln_r)
        x = (phi - phi_J) * g
        tail = _tail(b)
        E2 = _exp((q + w) * ln_r + _poly(x, tail))  # f2 / b0 times rate^(q + w)
        F1 = _exp(q * ln_r + _poly(x, a))
        F2 = b[0] * E2
        dOdx = F1 * _dpoly(x, a) + F2 * _dpoly(x, tail)
        na, nb = self.order1 + 1, self.order2 + 1
        J = np.empty((phi.size, len(theta)))
        J[:, 0] = -dOdx * g
        J[:, 1] = (F1 + F2) * ln_r
        J[:, 2] = -dOdx * x * ln_r
        J[:, 3] = F2 * ln_r
        V = _vander(x, max(na, nb))  # x^0.. once for both polynomials
        J[:, 4 : 4 + na] = F1[:, None] * V[:, :na]
        J[:, 4 + na] = E2
        J[:, 5 + na :] = F2[:, None] * V[:, 1:nb]
        return J

    def prior(self, theta):
        """Prior residuals b_n prior_x^n / prior_width (n >= 1) and their Jacobian J, or None.
        Linear: the residuals are J @ theta, and J does not depend on theta."""
        if self.prior_width is None or self.order2 < 1:
            return None
        nb = self.order2 + 1
        scale = self.prior_x ** np.arange(1, nb) / self.prior_width
        J = np.zeros((nb - 1, len(theta)))
        first = 6 + self.order1  # index of b_1
        J[np.arange(nb - 1), first + np.arange(nb - 1)] = scale
        return theta[first : first + nb - 1] * scale, J


@dataclass(frozen=True)
class LogModel:
    """Eq. (47): theta = (phi_J, q, inv_znu, c1, c2, a_0..a_order)."""

    order: int = 5
    key: str = "log"

    @property
    def names(self) -> tuple[str, ...]:
        return ("phi_J", "q", "inv_znu", "c1", "c2") + tuple(f"a{n}" for n in range(self.order + 1))

    def value(self, theta, phi, ln_r):
        phi_J, q, s, c1, c2 = theta[:5]
        lnL = np.log(np.abs(ln_r))
        x = (phi - phi_J) * np.exp(-s * ln_r - c2 * lnL)
        return _exp(q * ln_r + c1 * lnL + _poly(x, theta[5:]))

    def jacobian(self, theta, phi, ln_r):
        phi_J, q, s, c1, c2 = theta[:5]
        lnL = np.log(np.abs(ln_r))
        g = np.exp(-s * ln_r - c2 * lnL)
        x = (phi - phi_J) * g
        O = _exp(q * ln_r + c1 * lnL + _poly(x, theta[5:]))
        dP = O * _dpoly(x, theta[5:])
        J = np.empty((phi.size, len(theta)))
        J[:, 0] = -dP * g
        J[:, 1] = O * ln_r
        J[:, 2] = -dP * x * ln_r
        J[:, 3] = O * lnL
        J[:, 4] = -dP * x * lnL
        J[:, 5:] = O[:, None] * _vander(x, self.order + 1)
        return J


def make_model(kind: str, *, order: int | None = None, order2: int | None = None):
    """The model object for ``kind`` in {'leading', 'corrections', 'log'} with its orders.

    Defaults follow the paper: 5 for Eq. (35) and (47), (4, 3) for Eq. (36).
    """
    if kind == "leading":
        return LeadingModel(order=5 if order is None else order)
    if kind == "corrections":
        return CorrectionsModel(
            order1=4 if order is None else order, order2=3 if order2 is None else order2
        )
    if kind == "log":
        return LogModel(order=5 if order is None else order)
    raise AnalysisError(f"model must be 'leading', 'corrections' or 'log', got {kind!r}")
