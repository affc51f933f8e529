"""Terminal (third-order) sliding mode design and law of Ekbote et al., Section 4.

From the linearisation ``z' = A z + B v`` about hover (``z = x - x*``, ``v = tau
- tau*``), two sliding functions ``s_i = C_i^T z`` with ``C_i`` in the left null
space of ``[B AB]`` have relative degree 3; in the Brunovsky coordinates
``xi = (s1, s1', s1'', s2, s2', s2'')`` the loop is two triple integrators (7),
stabilised in finite time by the homogeneous law (8).

Departures from the print (docs/models.md, 'Departures from the TRMS paper'):
the printed (6) has a sign slip; the law used is
``v = (CA^2B)^-1 (v_ft - CA^3 z)``, which gives ``s^(3) = v_ft``.
Law (8) is read with each channel's own Brunovsky coordinates and every
fractional power as a signed power ``sign(x)|x|^a``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rotor_base.errors import ConfigError
from rotor_base.paramspec import spec
from rotor_base.powers import signed_power_k
from rotor_control.tsmc.kernels import finite_time_k, tsmc_torque_k

Array = NDArray[np.float64]


@dataclass(frozen=True)
class TsmcGains:
    """Gains of the finite-time law (8) (paper, Section 5)."""

    l21: float = spec(1.6, "law (8), channel 1, inner gain [-]", positive=True)
    l22: float = spec(1.2, "law (8), channel 2, inner gain [-]", positive=True)
    l31: float = spec(6.0, "law (8), channel 1, outer gain [-]", positive=True)
    l32: float = spec(8.0, "law (8), channel 2, outer gain [-]", positive=True)
    boundary_layer: float = spec(0.0, "homogeneous radius rho of the boundary layer of law "
                                 "(8) [units of s1]; 0 = the paper's law exactly "
                                 "(docs/chatter.md)", low=0.0, high=1.0)


@dataclass(frozen=True)
class TsmcDesign:
    """The computed design.

    Attributes
    ----------
    C : ndarray, shape (2, 6)
        Rows ``C1^T``, ``C2^T``: orthonormal basis of the left null space of [B AB].
    CA2B : ndarray, shape (2, 2)
    CA3 : ndarray, shape (2, 6)
    T : ndarray, shape (6, 6)
        ``xi = T z``: rows ``C1, C1 A, C1 A^2, C2, C2 A, C2 A^2``.
    """

    C: Array
    CA2B: Array
    CA3: Array
    T: Array


def design_tsmc(A: Array, B: Array) -> TsmcDesign:
    """Compute C1, C2, CA^2B and the Brunovsky transform from ``A`` (6x6), ``B`` (6x2).

    The left null space comes from the SVD of ``[B AB]`` (the last two left
    singular vectors), as in the paper. Its basis is unique only up to a
    rotation; the SVD's is kept, with rows ordered so that ``C1`` is the
    pitch-dominant one and signs chosen so that the pitch (``C1``) and yaw
    (``C2``) entries are negative, the paper's convention.

    Raises
    ------
    ConfigError
        If ``A``/``B`` have the wrong shape, ``[B AB]`` has not full column
        rank, or ``CA^2B`` is singular (the pair is not controllable).
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    if A.shape != (6, 6) or B.shape != (6, 2):
        raise ConfigError(f"TSMC design needs A 6x6 and B 6x2, got {A.shape} and {B.shape}")
    M = np.hstack([B, A @ B])
    U, S, _ = np.linalg.svd(M)
    if S[-1] <= 1e-12 * S[0]:
        raise ConfigError(f"[B AB] is rank deficient (singular values {S}): no 2-D left "
                          "null space of the required kind")
    C = U[:, 4:].T.copy()
    if abs(C[1, 0]) > abs(C[0, 0]):
        C = C[::-1].copy()
    for i in range(2):
        if C[i, i] > 0:
            C[i] = -C[i]
    CA2B = C @ A @ A @ B
    if abs(np.linalg.det(CA2B)) < 1e-9 * np.linalg.norm(CA2B) ** 2:
        raise ConfigError(f"CA^2B is singular ({CA2B.tolist()}): the design does not exist")
    T = np.vstack([C[0], C[0] @ A, C[0] @ A @ A, C[1], C[1] @ A, C[1] @ A @ A])
    return TsmcDesign(C=C, CA2B=CA2B, CA3=C @ A @ A @ A, T=T)


def signed_power(x: float, a: float) -> float:
    """``sign(x) |x|^a``."""
    return float(signed_power_k(x, a))


def finite_time_input(x1: float, x2: float, x3: float, l2: float, l3: float,
                      rho: float = 0.0) -> float:
    """One channel of law (8): finite-time stabiliser of a triple integrator.

    ``v = -l3 sig(l2 sig(w)^(1/9) + x3)^(3/5)``, ``w = x1^5 + sig(x2)^(45/7)``;
    homogeneous with weights (1, 7/9, 5/9) and degree -2/9, so the settling
    time from ``(lam x1, lam^(7/9) x2, lam^(5/9) x3)`` is ``lam^(2/9)`` times
    that from ``(x1, x2, x3)``.

    Boundary layer (``rho`` > 0; a departure from the paper, for noise): the
    two fractional powers have infinite slope at 0, so any measurement noise
    near the origin becomes an unbounded command gain (the chatter of
    docs/chatter.md). Each power ``sig(y)^a`` is replaced, for ``|y|`` below
    ``delta``, by its chord ``delta^(a-1) y``, with ``delta`` the homogeneous
    image of ``rho``: ``rho^5`` for ``w`` (weight 5), ``rho^(5/9)`` for the
    outer argument (weight 5/9). Outside the two layers the law is (8)
    exactly. The layered law is the dilation of the ``rho = 1`` law,
    ``v_rho(xi) = rho^(1/3) v_1(xi1/rho, xi2/rho^(7/9), xi3/rho^(5/9))``, so
    its closed loop is (8)'s at every scale large against ``rho`` (homogeneous
    approximation): from far away it converges as (8) does, in finite time
    (no later than (8) itself, measured), into the neighbourhood
    ``N = {|xi1| + |xi2|^(9/7) + |xi3|^(9/5) <= 4 rho}`` (paper gains; the
    test measures the 4) and stays there. It does not go on to the origin:
    inside ``N`` the chord of the inner power is flat (``w`` is of order 5 in
    ``xi1``), so the state may circulate at the scale of ``rho``: practical,
    not exact, finite-time stability. Inside the layers the law is Lipschitz,
    so noise of size ``e`` moves the command by ``O(e)``, not by
    ``O(e^(1/3))``.
    """
    return float(finite_time_k(x1, x2, x3, l2, l3, rho))


def tsmc_input(design: TsmcDesign, gains: TsmcGains, z: Array) -> tuple[Array, Array]:
    """Torque deviation ``v`` [N m], shape (2,), and ``xi``, shape (6,), for deviation ``z``."""
    xi = np.empty(6)
    v = tsmc_torque_k(design.T, design.CA3, design.CA2B, gains.l21, gains.l22, gains.l31,
                      gains.l32, gains.boundary_layer, np.asarray(z, dtype=np.float64), xi)
    return np.array(v), xi
