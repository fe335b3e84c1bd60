"""Standard errors corrected for coloured residuals: an autoregressive residual model at all lags.

The Cramer-Rao bound M^-1 assumes white residuals. Flight-data residuals are coloured
(turbulence, model error), which makes it optimistic. With S_i = dy(i)/dtheta the output
sensitivities at sample i, R the weighting (measurement-noise) covariance, W = R^-1 and
Rvv(k) = E v(i) v(i + k)' the residual autocovariance (ny x ny, all output pairs), the
covariance of the estimate is the sandwich (Klein & Morelli 2006, sections 5.2 and 6.x;
Morelli & Klein, J. Aircraft 34(2), 1997)

    Cov(theta) = M^-1 [ sum_i sum_j S_i' W Rvv(j - i) W S_j ] M^-1,   Rvv(-k) = Rvv(k)',

summed within each maneuver. Equation error is the one-output case with S = X and W = 1.

Default (``method="ar"``), per maneuver:

1. a vector autoregression v(i) = sum_k A_k v(i - k) + e(i) fitted to the residuals by
   Yule-Walker (the block-Toeplitz equations of the biased sample autocovariances, whose
   solution is stable and reproduces them at lags 0..p), order p by AIC (Akaike 1974) up to
   ``MAX_AR_ORDER`` and N / (10 ny); white residuals give p = 0;
2. its autocovariance extended to every lag by its own recursion
   Rvv(k)' = sum_m A_m Rvv(k - m)' (until the slowest root has decayed to 1e-13) and the
   double sum taken over all lags: a block-Toeplitz product applied by FFT, no truncation;
3. the fitted-residual correction: the residuals are v = (I - H) e, H = S M^-1 S' W, so their
   sample autocovariance is biased low (orthogonal to S: the loss is at the frequencies the
   sensitivities live at, largest for slowly varying regressors and strongly coloured noise).
   Under the current model Sigma, E[sample Rvv(k)] = 1/N sum_i blocks (i, i + k) of
   Sigma - H Sigma - Sigma H' + H Sigma H' (H Sigma from the Toeplitz product of step 2,
   H Sigma H' = S Cov(theta) S'); the AR model of the same order is refitted to
   sample + model - expected, until no variance changes by more than ``BIAS_TOL``
   (at most ``BIAS_ITERATIONS`` steps; a step with no stationary solution is not taken).
   At the fixed point the model's expected residual autocovariances equal the observed ones
   (a method-of-moments / REML-like estimate; for white residuals it is the N / (N - p)
   degrees-of-freedom correction of s^2).

This is the parametric prewhitened long-run covariance (Andrews & Monahan, Econometrica
60(4), 1992; den Haan & Levin 1997) with the fitted-residual bias removed. Morelli's banded sum
of the sample autocovariance (``method="morelli"``, as SIDPAC's ``r_colores``: lags
|i - j| <= L, ``auto_max_lag``) is kept for comparison: since sum_i S_i' W v(i) = 0 the
sample lag sum over all lags is exactly zero and over a window L it shrinks toward 0 as L
grows (the known downward bias of kernel / HAC estimators from fitted residuals). Monte Carlo
(``benchmarks/colored_monte_carlo.py``, N = 400, AR(1) residuals, scatter of the estimates /
mean SE; 1 is right; full run, 400 / 300 draws), regression on four slowly varying regressors,
rho 0 / 0.5 / 0.8 / 0.95: Morelli 1.07-1.12 / 1.13-1.20 / 1.25-1.44 / 1.36-2.35, this method
1.02-1.07 / 1.02-1.06 / 1.02-1.06 / 0.99-1.05; linear short-period output error: Morelli
0.98-1.06 / 1.03-1.12 / 1.06-1.20 / 1.16-1.28, this method 0.93-1.01 / 0.93-1.02 / 0.93-1.02 /
0.99-1.10. Known limit: a finite AR order only approximates coloured plus white noise (an
ARMA process; turbulence seen through sensor noise): AR(1) rho 0.9 plus white noise of equal
variance gives 1.02-1.23, turbulent short periods 1.14 (120 runs; Morelli 1.26). A Bartlett
kernel stage on the prewhitened residuals (Andrews & Monahan's second step) does not recover
it (tried: unchanged, the fitted residuals lack that low-frequency power); a smaller order
penalty (``AIC_PENALTY`` 1) halves it at 1-3 % more scatter / SE for white residuals.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

MIN_LAG = 5  # smallest lag window of the correction
BAND = 1.96  # 95 % white-noise band of a normalised autocorrelation: +-BAND/sqrt(N)
BIAS_ITERATIONS = 8  # most fixed-point steps of the fitted-residual correction
BIAS_TOL = 2e-3  # ... until no variance changes by more than this fraction
CHUNK = 32  # lags per step of the autocovariance recursion
MAX_ROOT = 0.999  # largest modulus of an AR root accepted (closer to 1: not stationary)
AIC_PENALTY = 2.0  # per coefficient: Akaike's criterion
MAX_AR_ORDER = 20  # largest order of the residual autoregression (also at most N / (10 ny))


def autocovariance(v: np.ndarray, max_lag: int) -> np.ndarray:
    """Rvv(k) = 1/N sum_i v(i) v(i + k)' for k = 0 .. max_lag: (max_lag + 1, ny, ny) for
    residuals ``v`` (N, ny) or (N,) (then (max_lag + 1, 1, 1)); cross-correlations by FFT."""
    v = np.asarray(v, dtype=float)
    if v.ndim == 1:
        v = v[:, None]
    n = v.shape[0]
    nfft = 1 << int(np.ceil(np.log2(2 * n)))
    f = np.fft.rfft(v, nfft, axis=0)
    # r[k, a, b] = sum_i v_a(i) v_b(i + k): conj(F_a) F_b
    r = np.fft.irfft(np.conj(f)[:, :, None] * f[:, None, :], nfft, axis=0)
    return r[: max_lag + 1] / n


def auto_max_lag(v: np.ndarray) -> int:
    """Lag window L: three times the first lag at which the residual autocorrelation of every
    output drops inside its 95 % white-noise band +-1.96/sqrt(N), at least ``MIN_LAG``, at most
    N/4."""
    v = np.asarray(v, dtype=float)
    if v.ndim == 1:
        v = v[:, None]
    n = v.shape[0]
    r = autocovariance(v - v.mean(axis=0), n // 4)
    diag = np.einsum("kaa->ka", r)
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = np.abs(diag[1:] / diag[0])
    firsts = []
    for a in range(v.shape[1]):
        inside = np.nonzero(~(rho[:, a] >= BAND / np.sqrt(n)))[0]
        firsts.append(int(inside[0]) + 1 if inside.size else n // 4)
    return int(min(max(3 * max(firsts), MIN_LAG), n // 4))


def lag_sum(sw: np.ndarray, rvv: np.ndarray, *, taper: bool = False) -> np.ndarray:
    """sum_i sum_j sw_i' Rvv(i - j) sw_j over |i - j| <= L for weighted sensitivities ``sw``
    (N, ny, p) (= R^-1 S) and autocovariances ``rvv`` (L + 1, ny, ny); returns (p, p).
    ``taper`` weights lag k by 1 - k/(L + 1) (Bartlett), which makes the sum positive
    semidefinite."""
    n, _, p = sw.shape
    lags = min(rvv.shape[0], n)
    flat = sw.reshape(-1, p)
    mid = flat.T @ np.einsum("ab,kbq->kaq", rvv[0], sw).reshape(-1, p)
    for k in range(1, lags):
        a = sw[:-k].reshape(-1, p).T @ np.einsum("ab,kbq->kaq", rvv[k], sw[k:]).reshape(-1, p)
        mid += (1.0 - k / lags if taper else 1.0) * (a + a.T)
    return 0.5 * (mid + mid.T)


def _psd(a: np.ndarray) -> bool:
    w = np.linalg.eigvalsh(a)
    return bool(w[0] >= -1e-10 * max(w[-1], 0.0))


def _block_toeplitz(rvv: np.ndarray, p: int) -> tuple[np.ndarray, np.ndarray]:
    """Yule-Walker matrix (block (j, k) = Gamma(k - j), Gamma(-m) = Gamma(m)') and right-hand
    side [Gamma(1) .. Gamma(p)] of order p, Gamma(k) = Rvv(k)' = E v(i + k) v(i)'."""
    ny = rvv.shape[1]
    g = np.transpose(rvv[: p + 1], (0, 2, 1))
    both = np.concatenate([rvv[p - 1 : 0 : -1], g[:p]]) if p else g[:0]  # Gamma(-(p-1)..p-1)
    j, k = np.meshgrid(np.arange(p), np.arange(p), indexing="ij")
    big = both[k - j + p - 1].transpose(0, 2, 1, 3).reshape(p * ny, p * ny) if p else both
    return big.reshape(p * ny, p * ny), g[1 : p + 1].transpose(1, 0, 2).reshape(ny, p * ny)


def _solve(big: np.ndarray, rhs: np.ndarray, g: np.ndarray, p: int, ny: int):
    """Coefficients (p, ny, ny) and det of the innovation covariance of order p (leading
    blocks of ``big``, ``rhs``), or None when singular or not positive definite."""
    if p == 0:
        return np.zeros((0, ny, ny)), float(np.linalg.det(g[0]))
    m = p * ny
    try:
        a = np.linalg.solve(big[:m, :m].T, rhs[:, :m].T).T
    except np.linalg.LinAlgError:
        return None
    coef = a.reshape(ny, p, ny).transpose(1, 0, 2)
    return coef, float(np.linalg.det(g[0] - np.einsum("kab,kcb->ac", coef, g[1 : p + 1])))


def spectral_radius(coef: np.ndarray) -> float:
    """Largest modulus of the roots of the autoregression ``coef`` (p, ny, ny) (0 for p = 0)."""
    p, ny = coef.shape[0], coef.shape[1]
    if p == 0:
        return 0.0
    companion = np.eye(p * ny, k=-ny)
    companion[:ny] = coef.transpose(1, 0, 2).reshape(ny, p * ny)
    return float(np.max(np.abs(np.linalg.eigvals(companion))))


def _yule_walker(rvv: np.ndarray, p: int) -> tuple[np.ndarray, float] | None:
    """VAR(p) coefficients (p, ny, ny) solving the Yule-Walker equations for autocovariances
    ``rvv`` (>= p + 1, ny, ny) and det of the innovation covariance; None when they have no
    stable solution (roots below ``MAX_ROOT``) with a positive definite innovation covariance."""
    big, rhs = _block_toeplitz(rvv, p)
    fit = _solve(big, rhs, np.transpose(rvv[: p + 1], (0, 2, 1)), p, rvv.shape[1])
    if fit is None or not fit[1] > 0 or not spectral_radius(fit[0]) < MAX_ROOT:
        return None
    return fit


def var_fit(v: np.ndarray, max_order: int = MAX_AR_ORDER) -> tuple[np.ndarray, np.ndarray]:
    """Yule-Walker vector autoregression of residuals ``v`` (N, ny) or (N,), order by AIC:
    the coefficients A (p, ny, ny) (v(i) = sum_k A_k v(i - k) + e) and the sample
    autocovariances Rvv(0..p) (p + 1, ny, ny) it reproduces. p = 0 for white residuals."""
    v = np.asarray(v, dtype=float)
    if v.ndim == 1:
        v = v[:, None]
    n, ny = v.shape
    pmax = int(max(0, min(max_order, n // (10 * ny))))
    rvv = autocovariance(v, pmax)
    big, rhs = _block_toeplitz(rvv, pmax)
    g = np.transpose(rvv, (0, 2, 1))
    best: tuple[float, np.ndarray] | None = None
    for p in range(pmax + 1):
        fit = _solve(big, rhs, g, p, ny)
        if fit is None or not fit[1] > 0:
            break
        aic = n * np.log(fit[1]) + AIC_PENALTY * p * ny * ny
        # stationary in theory (a positive definite sample sequence); round-off aside
        if (best is None or aic < best[0]) and spectral_radius(fit[0]) < 1.0:
            best = (aic, fit[0])
    coef = best[1] if best is not None else np.zeros((0, ny, ny))
    return coef, rvv[: coef.shape[0] + 1]


def var_autocovariance(coef: np.ndarray, rvv0: np.ndarray, n_lags: int) -> np.ndarray:
    """Rvv(k) for k = 0 .. n_lags - 1 of the autoregression ``coef`` (p, ny, ny) whose lags
    0..p are ``rvv0``, by its recursion Gamma(k) = sum_m A_m Gamma(k - m), up to the lag where
    the slowest root has decayed to 1e-13 (shorter output: zero beyond)."""
    p, ny = coef.shape[0], rvv0.shape[1]
    if p == 0:
        return rvv0[:1].copy()
    rad = spectral_radius(coef)
    need = n_lags  # not stationary (round-off): every lag
    if rad < 1.0:
        need = p + 1 + (int(np.log(1e-13) / np.log(rad)) if rad > 0 else 0)
    n_lags = max(min(n_lags, need), p + 1)
    if ny == 1:
        den = np.concatenate([[1.0], -coef[:, 0, 0]])
        from scipy.signal import lfilter, lfiltic  # here: scipy.signal costs 1.5 s at import

        zi = lfiltic([1.0], den, rvv0[p:0:-1, 0, 0])
        tail = lfilter([1.0], den, np.zeros(n_lags - p - 1), zi=zi)[0]
        return np.concatenate([rvv0[: p + 1, 0, 0], tail])[:, None, None]
    # chunks of CHUNK lags: X_k = [Gamma(k); ..; Gamma(k - p + 1)], X_(k+j) = F^j X_k (F the
    # companion matrix), Gamma(k + j) = (first block row of F^j) X_k
    m = p * ny
    companion = np.eye(m, k=-ny)
    companion[:ny] = coef.transpose(1, 0, 2).reshape(ny, m)
    rows = np.empty((CHUNK, ny, m))
    rows[0] = companion[:ny]
    for j in range(1, CHUNK):
        rows[j] = rows[j - 1] @ companion
    g = list(np.transpose(rvv0[: p + 1], (0, 2, 1)))  # Gamma(0..p)
    while len(g) < n_lags:
        state = np.concatenate(g[: -p - 1 : -1])  # Gamma(k), .., Gamma(k - p + 1)
        g.extend(rows @ state)
    return np.transpose(np.array(g[:n_lags]), (0, 2, 1))


def toeplitz_apply(sw: np.ndarray, rvv: np.ndarray, cache: dict | None = None) -> np.ndarray:
    """T_i = sum_j Cov(v_i, v_j) sw_j (N, ny, p) for weighted sensitivities ``sw`` (N, ny, p)
    and autocovariances ``rvv`` (L, ny, ny), Cov(v_i, v_(i+k)) = Rvv(k), Rvv(-k) = Rvv(k)',
    zero beyond lag L - 1 (L <= N); a block-Toeplitz product by FFT (``cache``: a dict kept
    between calls with the same ``sw`` holds its transforms)."""
    n = sw.shape[0]
    lags = min(rvv.shape[0], n)
    # T_i = sum_m C(m) sw_(i+m), C(m) = Rvv(m) (m >= 0), Rvv(-m)' (m < 0): a convolution
    # with K(d) = C(-d), d = -(lags - 1) .. lags - 1
    kern = np.concatenate([rvv[lags - 1 : 0 : -1], np.transpose(rvv[:lags], (0, 2, 1))])
    nfft = 1 << int(np.ceil(np.log2(n + lags - 1)))  # no wrap-around into T_0 .. T_(N-1)
    kf = np.fft.rfft(kern, nfft, axis=0)
    if cache is None:
        cache = {}
    if nfft not in cache:
        cache[nfft] = np.fft.rfft(sw, nfft, axis=0)
    uf = cache[nfft]
    t = np.fft.irfft(np.einsum("fab,fbp->fap", kf, uf), nfft, axis=0)
    return t[lags - 1 : lags - 1 + n]


def toeplitz_sum(sw: np.ndarray, rvv: np.ndarray) -> np.ndarray:
    """sum_i sum_j sw_i' Cov(v_i, v_j) sw_j over all lags (``toeplitz_apply``); (p, p)."""
    p = sw.shape[2]
    mid = sw.reshape(-1, p).T @ toeplitz_apply(sw, rvv).reshape(-1, p)
    return 0.5 * (mid + mid.T)


def _lagged(a: np.ndarray, m: np.ndarray, b: np.ndarray, lags: int) -> np.ndarray:
    """sum_i a_i m b_(i+k)' for k = 0 .. lags - 1: (lags, ny, ny) from a, b (N, ny, p)."""
    n = a.shape[0]
    am = np.ascontiguousarray((a @ m).transpose(1, 0, 2))  # (ny, N, p)
    bt = np.ascontiguousarray(b.transpose(1, 0, 2))
    ny = a.shape[1]
    return np.stack([am[:, : n - k].reshape(ny, -1) @ bt[:, k:].reshape(ny, -1).T
                     for k in range(lags)])  # fmt: skip


@dataclass
class _Maneuver:
    s: np.ndarray  # sensitivities (N, ny, p)
    sw: np.ndarray  # R^-1 S
    cols: np.ndarray
    sample: np.ndarray  # sample autocovariances of the residuals, lags 0..p
    coef: np.ndarray  # VAR coefficients (p, ny, ny)
    model: np.ndarray  # the model's autocovariance at lags 0..p
    t: np.ndarray | None = None  # Cov(v) R^-1 S under the model
    part: np.ndarray | None = None
    ffts: dict = field(default_factory=dict)  # transforms of sw


def _ar_middle(items: list[_Maneuver], n_all: int) -> np.ndarray:
    mid = np.zeros((n_all, n_all))
    for it in items:
        rvv = var_autocovariance(it.coef, it.model, it.s.shape[0])
        it.t = toeplitz_apply(it.sw, rvv, it.ffts)
        p = it.sw.shape[2]
        part = it.sw.reshape(-1, p).T @ it.t.reshape(-1, p)
        it.part = 0.5 * (part + part.T)
        mid[np.ix_(it.cols, it.cols)] += it.part
    return mid


def _ar_covariance(
    m_inv: np.ndarray,
    sens: Sequence[np.ndarray],
    res: Sequence[np.ndarray],
    cols: Sequence[Sequence[int]],
    w: np.ndarray,
) -> tuple[np.ndarray, int]:
    """The ``"ar"`` method of ``corrected_covariance`` (module docstring)."""
    items = []
    for s, v, c in zip(sens, res, cols, strict=True):
        coef, sample = var_fit(v)
        sw = np.einsum("yz,kzp->kyp", w, s)
        items.append(_Maneuver(s, sw, np.asarray(list(c), dtype=int), sample, coef, sample))
    n_all = m_inv.shape[0]
    mid = _ar_middle(items, n_all)
    for _ in range(BIAS_ITERATIONS):
        cov = m_inv @ mid @ m_inv
        for it in items:
            n, lags = it.s.shape[0], it.coef.shape[0] + 1
            mi, ci = m_inv[np.ix_(it.cols, it.cols)], cov[np.ix_(it.cols, it.cols)]
            # E[sample autocovariance of the fitted residuals (I - H) v] under the model:
            # blocks (i, i + k) of Sigma - H Sigma - Sigma H' + H Sigma H', H = S M^-1 S' R^-1
            k = np.arange(lags)[:, None, None]
            h_sig = _lagged(it.s, mi, it.t, lags) + _lagged(it.t, mi, it.s, lags)
            expect = ((n - k) * it.model - h_sig + _lagged(it.s, ci, it.s, lags)) / n
            target = it.sample + it.model - expect
            fit = _yule_walker(target, lags - 1)
            if fit is not None:  # else keep the last model (no stationary one fits)
                it.coef, it.model = fit[0], target
        new = _ar_middle(items, n_all)
        d_old, d_new = np.diag(m_inv @ mid @ m_inv), np.diag(m_inv @ new @ m_inv)
        mid = new
        if np.all(np.abs(d_new - d_old) <= BIAS_TOL * np.abs(d_new)):
            break
    return m_inv @ mid @ m_inv, max([0] + [it.coef.shape[0] for it in items])


def corrected_covariance(
    m_inv: np.ndarray,
    sens: Sequence[np.ndarray],
    res: Sequence[np.ndarray],
    cols: Sequence[Sequence[int]],
    w: np.ndarray,
    max_lag: int | None = None,
    *,
    method: str = "ar",
) -> tuple[np.ndarray, int]:
    """Coloured-residual covariance of all unknowns and the largest AR order (``"ar"``) or lag
    window (``"morelli"``) used.

    Per maneuver: sensitivities ``sens`` (N, ny, p_local) of its unknowns ``cols`` (indices
    into the full vector), residuals ``res`` (N, ny); ``w`` = R^-1; ``m_inv`` the inverse
    information matrix of all unknowns. ``method="ar"`` (default): the autoregression fitted
    to the residuals, corrected for the fit, at all lags (module docstring); a given
    ``max_lag`` selects ``"morelli"``: the banded sample lag sum over |i - j| <= ``max_lag``
    (None: ``auto_max_lag`` per maneuver), Bartlett-tapered for a maneuver whose plain sum is
    not positive semidefinite, so no variance comes out negative.
    """
    if max_lag is not None:
        method = "morelli"
    if method == "ar":
        return _ar_covariance(m_inv, sens, res, cols, w)
    if method != "morelli":
        raise ValueError(f"corrected_covariance: method {method!r} is not 'ar' or 'morelli'")
    n_all = m_inv.shape[0]
    mid = np.zeros((n_all, n_all))
    lags = [0]
    for s, v, c in zip(sens, res, cols, strict=True):
        sw = np.einsum("yz,kzp->kyp", w, s)
        lag = auto_max_lag(v) if max_lag is None else int(min(max_lag, v.shape[0] - 1))
        lags.append(lag)
        rvv = autocovariance(v, lag)
        part = lag_sum(sw, rvv)
        if not _psd(part):
            part = lag_sum(sw, rvv, taper=True)
        mid[np.ix_(c, c)] += part
    return m_inv @ mid @ m_inv, max(lags)


def std_from(cov: np.ndarray) -> np.ndarray:
    """Square roots of a covariance diagonal (negative round-off clipped to 0)."""
    return np.sqrt(np.clip(np.diag(cov), 0.0, None))
