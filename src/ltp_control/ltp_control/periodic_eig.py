"""Eigenvalues of a product of matrices F_0 F_1 ... F_{q-1} (Floquet multipliers of periodic systems).

``periodic_eigenvalues`` never forms the product. It reduces the factors by orthogonal transforms
F_k <- Q_k' F_k Q_{k+1} (Q_q = Q_0, so the product only undergoes the similarity Q_0) to periodic
Hessenberg-triangular form (F_0 upper Hessenberg, F_1..F_{q-1} upper triangular) and then to
periodic real Schur form by the periodic QR algorithm (Bojanczyk, Golub & Van Dooren 1992; Hench &
Laub 1994; Kressner 2001/2005): implicit double-shift Francis steps whose bulge is chased through
all factors, deflation at negligible subdiagonal entries of F_0, and deflation of singular factors
(a negligible diagonal entry of a triangular factor is moved into the Hessenberg factor by two
unshifted sweeps that meet at it, which isolates an exact zero eigenvalue). Each eigenvalue is the
product of the diagonal entries of the factors (1x1 blocks) or of a 2x2 periodic block, whose two
eigenvalues come from a complex single-shift periodic QR on the 2x2 factors; the products are
accumulated as mantissa and binary exponent, so no intermediate overflows or underflows.

Every transform is orthogonal and acts on one factor at a time: the computed eigenvalues are exact
for factors F_k + E_k with ||E_k|| ~ eps ||F_k||, so multipliers that are well determined by the
factors (e.g. 1e-30 next to 1e10 at N = 24) come out to nearly full relative accuracy, where the
eigenvalues of the explicit product (``product_eigenvalues``) carry an absolute error of about
eps ||F_0 ... F_{q-1}||. A diagonal similarity common to all factors (``balance=True``, powers of 2,
so exact) first equilibrates badly scaled state coordinates.

The iteration itself is in :mod:`ltp_control._periodic_qr` (compiled by numba). Should it not
converge, the eigenvalues come from the cyclic matrix instead (:func:`cyclic_eigenvalues`): the
eigenvalues of the qn x qn block-cyclic matrix with the factors on its block superdiagonal are the
q-th roots of the product's, and its standard QR is backward stable for the factors too, only
O((qn)^3) instead of O(q n^3).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from numpy.typing import ArrayLike

from ._periodic_qr import hessenberg_triangular, periodic_qr


class PeriodicQRWarning(RuntimeWarning):
    """The periodic QR iteration did not converge; the slower cyclic-matrix route was taken."""


def cyclic_eigenvalues(factors: ArrayLike) -> np.ndarray:
    """Eigenvalues of F_0 F_1 ... F_{q-1} from the block-cyclic matrix of the factors.

    The matrix Z with blocks Z[k, k+1] = F_k (indices mod q) satisfies Z^q = blockdiag of the q
    cyclic products, so its eigenvalues are the q-th roots of the product's eigenvalues, each root
    once. One root per eigenvalue is kept: the one whose argument lies in a window of width
    2 pi / q (each eigenvalue has exactly one root there; the window is turned off the real axis so
    that real eigenvalues, whose roots sit at multiples of pi / q, never fall on its edge). The
    kept roots are raised to the q-th power through their logarithm, so tiny products underflow
    to 0 rather than to NaN. Z's eigenvalues are backward stable for Z, a structured perturbation
    of the factors, so small multipliers keep their relative accuracy as with the periodic QR, at
    O((qn)^3) work.

    Parameters
    ----------
    factors : array_like, shape (q, n, n)
        Leftmost first.

    Returns
    -------
    ndarray, shape (n,), complex
    """
    F = np.asarray(factors, dtype=float)
    q, n, _ = F.shape
    Z = np.zeros((q * n, q * n))
    for k in range(q):
        j = (k + 1) % q
        Z[k * n : (k + 1) * n, j * n : (j + 1) * n] = F[k]
    lam = np.linalg.eigvals(Z)
    width = 2.0 * np.pi / q
    centre = 0.3183098861837907 * width / 2.0  # 1/pi of a half width: off every multiple of pi / q
    offset = np.mod(np.angle(lam) - centre + width / 2.0, 2.0 * np.pi)  # in [0, width): inside
    keep = np.argsort(offset)[:n]  # exactly the n inside, up to rounding at the edges
    root = lam[keep].astype(complex)
    out = np.zeros_like(root)  # an exact zero root is a zero eigenvalue (log would give nan)
    nz = root != 0
    with np.errstate(over="ignore", under="ignore"):
        out[nz] = np.exp(q * np.log(root[nz]))
    return out


def product_eigenvalues(factors: np.ndarray) -> np.ndarray:
    """Eigenvalues of the explicit product F_0 F_1 ... F_{q-1} (factors leftmost first).

    O(q n^3) BLAS-3 work, much faster than :func:`periodic_eigenvalues` for large n; absolute
    accuracy about eps * ||product||, ample for stability checks of well-conditioned (e.g.
    closed-loop) products, not for tiny multipliers of long products.

    Parameters
    ----------
    factors : ndarray, shape (q, n, n)

    Returns
    -------
    ndarray, shape (n,), complex
    """
    q, n, _ = factors.shape
    P = np.eye(n)
    for F in factors:
        P = P @ F
    return np.linalg.eigvals(P).astype(complex)


def periodic_eigenvalues(factors: ArrayLike, *, balance: bool = True) -> np.ndarray:
    """Eigenvalues of the product F_0 F_1 ... F_{q-1} by the periodic QR algorithm.

    Parameters
    ----------
    factors : array_like, shape (q, n, n)
        The factors, leftmost first (for the monodromy A_{N-1} ... A_0 pass ``A[::-1]``).
    balance : bool
        Scale the state coordinates by a diagonal similarity common to all factors first
        (exact: powers of 2); see the module docstring.

    Returns
    -------
    ndarray, shape (n,), complex
        Eigenvalues in the order they deflate (not sorted); complex ones in conjugate pairs. A value
        beyond the floating-point range is returned as 0 or inf.

    Raises
    ------
    ValueError
        If ``factors`` is not a finite (q, n, n) stack.
    Warns
    -----
    PeriodicQRWarning
        When the periodic QR iteration does not converge and the cyclic matrix is used instead.
    """
    F = np.array(factors, dtype=float)
    if F.ndim != 3 or F.shape[1] != F.shape[2] or F.shape[0] < 1:
        raise ValueError(f"factors: expected a (q, n, n) stack with q >= 1, got shape {F.shape}")
    if not np.all(np.isfinite(F)):
        raise ValueError("factors: contains NaN or Inf")
    q, n, _ = F.shape
    if n == 0:
        return np.zeros(0, dtype=complex)
    if balance and n > 1:
        F = _balanced(F)
    G = np.ascontiguousarray(F)
    hessenberg_triangular(G)
    mant, expo, paired, info = periodic_qr(G)
    if info:
        warnings.warn(
            f"periodic QR did not converge after {info} iterations (n = {n}, q = {q} factors); "
            "using the block-cyclic matrix (slower, also backward stable)",
            PeriodicQRWarning,
            stacklevel=2,
        )
        return cyclic_eigenvalues(F)
    with np.errstate(over="ignore", under="ignore"):
        w = np.ldexp(mant.real, expo) + 1j * np.ldexp(mant.imag, expo)
    return _pair_conjugates(w, paired)


# ---------------------------------------------------------------------------- preprocessing
def _balanced(F: np.ndarray) -> np.ndarray:
    """D^{-1} F_k D with the diagonal D (powers of 2) that balances M = sum_k |F_k| / ||F_k||.

    Parlett & Reinsch's iteration, as in LAPACK's xGEBAL without permutations: d_i is scaled by the
    power of 2 that best equalizes the off-diagonal 1-norms of row and column i of D^{-1} M D,
    while that lowers their sum by 5 %.
    """
    norms = np.linalg.norm(F, axis=(1, 2))
    M = np.sum(np.abs(F) / np.where(norms > 0, norms, 1.0)[:, None, None], axis=0)
    np.fill_diagonal(M, 0.0)
    n = M.shape[0]
    logd = np.zeros(n)
    for _ in range(100):
        changed = False
        for i in range(n):
            d = np.exp2(logd - logd[i])
            c = float(M[:, i] @ (1.0 / d))
            r = float(M[i] @ d)
            if c == 0.0 or r == 0.0:
                continue
            k = round(0.5 * math.log2(r / c))
            if k and c * 2.0**k + r * 2.0**-k < 0.95 * (c + r):
                logd[i] += k
                changed = True
        if not changed:
            break
    return F * np.exp2(logd[None, None, :] - logd[None, :, None])


def _pair_conjugates(w: np.ndarray, paired: np.ndarray) -> np.ndarray:
    """Make the two eigenvalues of each 2x2 block a real pair or an exact conjugate pair."""
    w = w.copy()
    for i in np.flatnonzero(paired == 1):
        a, b = w[i], w[i + 1]
        if abs(a.imag) + abs(b.imag) <= abs(a - np.conj(b)):
            w[i], w[i + 1] = a.real, b.real
        else:
            mid = 0.5 * (a + np.conj(b))
            w[i], w[i + 1] = mid, np.conj(mid)
    return w
