"""The paper's published values, once.

P. Vågberg, P. Olsson and S. Teitel, *Critical scaling of Bagnold rheology at the jamming
transition of frictionless two-dimensional disks*, Phys. Rev. E 93, 052902 (2016): every number
of it that the code uses, each with where the paper gives it. Imports nothing of the project, so
that both ``bagnold_analysis`` and ``bagnoldwf`` can read it.
"""

from __future__ import annotations

#: Fig. 1's phi_J, which with INV_ZNU defines its scaling variable x = (phi - phi_J)/rate^(1/znu);
#: Table I's central value
PHI_J = 0.84335
#: Fig. 1's 1/(z nu); Table I's central value
INV_ZNU = 0.32
#: the phi_J that bagnoldwf's "paper" strain rule (Sec. II: longer runs closer to phi_J) defaults
#: to: PHI_J rounded to 4 decimals, kept at 0.8434 (not PHI_J) so that the strains of existing
#: plans do not change
STRAIN_RULE_PHI_J = 0.8434
#: Sec. V A: |x| <= 0.4, the paper's working window of the fits (also Fig. 1's outer contour of
#: |x| and the x_max of Fig. 5's collapse)
X_MAX = 0.4
#: Sec. V A: the paper fits only 0.838 <= phi <= 0.846 around its phi_J
PHI_WINDOW = (0.838, 0.846)
#: Sec. II: the system size and the largest and smallest rate (1/tau_e) of the paper's runs
N = 262144
RATE_MAX = 1e-4
RATE_MIN = 2e-8

#: Table I (Bagnoldian, harmonic; corrections fits of p and sigma together): name -> (value, error)
TABLE_I = {"phi_J": (PHI_J, 0.0001), "q": (0.38, 0.05), "inv_znu": (INV_ZNU, 0.02),
           "beta": (5.0, 0.4), "y": (1.15, 0.05), "omega_z": (0.35, 0.07),
           "omega_nu": (1.1, 0.3)}  # fmt: skip
#: Sec. V A, Fig. 7: the leading-fit beta by window, rate_max -> {observable: (value, error)}
#: (error None: the paper gives none)
LEADING_BETA = {1e-4: {"p": (3.8, None), "sigma": (3.8, None)},
                5e-6: {"p": (4.35, 0.04), "sigma": (4.05, 0.04)}}  # fmt: skip
#: Sec. V D: the hard-core fits: the dilatancy law's phi_J and a (Fig. 15), omega/z of mu(rate),
#: Eq. (38), and the phi at which it is fitted (Fig. 14): name -> (value, error) or value
HARDCORE = {"dilatancy_phi_J": (0.84314, None), "a": (0.526, 0.006),
            "omega_z_mu": (0.41, 0.01), "phi_mu": 0.8434}  # fmt: skip
#: Sec. V D (after Peyneau and Roux): hard-core points are restricted to I = rate/sqrt(p) <= 1e-2
HARDCORE_I_MAX = 1e-2
#: Sec. V: the inertial numbers I = rate/sqrt(p) of the paper's hard-core data, (lowest, highest)
I_RANGE = (5e-5, 6e-3)
