"""Residual diagnostics of a fit, per output: autocorrelation with its ±1.96/√N whiteness band,
histogram with the normal density of the same mean and standard deviation, and the power
spectral density (Hann-windowed periodogram). The numbers (:func:`diagnose`) are pure numpy;
:func:`figure` draws them, one row per output, in the display units of :mod:`plots`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from .plots import _layout, display_unit

#: z of the two-sided 95 % band of the autocorrelation of white noise.
Z95 = 1.96


def autocorrelation(r: np.ndarray, max_lag: int) -> np.ndarray:
    """Sample autocorrelation ρ(k), k = 0..max_lag (biased estimator, ρ(0) = 1)."""
    x = np.asarray(r, dtype=float)
    x = x - x.mean()
    n = x.size
    denom = float(np.dot(x, x))
    if n < 2 or denom == 0.0:
        return np.r_[1.0, np.zeros(max_lag)]
    size = 1 << int(np.ceil(np.log2(2 * n)))  # zero-padded FFT: no circular wrap-around
    f = np.fft.rfft(x, size)
    acov = np.fft.irfft(f * np.conj(f), size)[: max_lag + 1]
    return acov / denom


def psd(r: np.ndarray, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided power spectral density [unit²/Hz] against frequency [Hz] of a uniformly
    sampled signal (mean removed, Hann window); its integral over frequency is the variance."""
    x = np.asarray(r, dtype=float)
    x = x - x.mean()
    w = np.hanning(x.size) if x.size > 2 else np.ones(x.size)
    spec = np.abs(np.fft.rfft(w * x)) ** 2 / (fs * float(np.sum(w**2)) or 1.0)
    spec[1:] *= 2.0
    if x.size % 2 == 0 and spec.size > 1:
        spec[-1] /= 2.0
    return np.fft.rfftfreq(x.size, 1.0 / fs), spec


def diagnose(t: np.ndarray, residual: np.ndarray, *, bins: int = 40) -> dict[str, Any]:
    """The three diagnostics of one residual (SI in, SI out); non-finite samples are dropped.

    Keys: n, dt [s], lag [s], acf [-], band (1.96/√N), outside (fraction of lags 1..max_lag
    outside the band; about 0.05 for white residuals), edges and density (histogram), mean,
    std, freq [Hz], psd [unit²/Hz].
    """
    t = np.asarray(t, dtype=float)
    r = np.asarray(residual, dtype=float)
    ok = np.isfinite(t) & np.isfinite(r)
    t, r = t[ok], r[ok]
    n = r.size
    if n < 8:
        raise ValueError(f"{n} finite residual samples: too few for diagnostics (need 8)")
    dt = float(np.median(np.diff(t)))
    if not dt > 0:
        raise ValueError("residual time base does not increase")
    max_lag = int(min(n - 1, max(20, n // 5)))
    acf = autocorrelation(r, max_lag)
    band = Z95 / np.sqrt(n)
    density, edges = np.histogram(r, bins=bins, density=True)
    freq, spec = psd(r, 1.0 / dt)
    return {
        "n": n,
        "dt": dt,
        "lag": np.arange(max_lag + 1) * dt,
        "acf": acf,
        "band": float(band),
        "outside": float(np.mean(np.abs(acf[1:]) > band)) if max_lag else 0.0,
        "edges": edges,
        "density": density,
        "mean": float(r.mean()),
        "std": float(r.std(ddof=1)),
        "freq": freq,
        "psd": spec,
    }


def figure(
    t: np.ndarray, pairs: Sequence[Mapping[str, Any]], units: Mapping[str, str]
) -> tuple[go.Figure, dict[str, dict[str, Any]]]:
    """One row per output with a residual: autocorrelation against lag [s] with the band,
    histogram [1/unit] with the normal density, PSD [unit²/Hz] (log scale) against frequency
    [Hz]. Returns the figure and the diagnostics per output (in SI)."""
    rows = [p for p in pairs if p.get("residual") is not None]
    n = max(len(rows), 1)
    fig = make_subplots(rows=n, cols=3, horizontal_spacing=0.09,
                        vertical_spacing=min(0.3 / n, 0.2))  # fmt: skip
    out: dict[str, dict[str, Any]] = {}
    for i, p in enumerate(rows, start=1):
        name = p["output"]
        unit, k = display_unit(units.get(name, ""))
        try:
            d = diagnose(t, p["residual"])
        except ValueError:
            continue
        out[name] = d
        first = i == 1
        fig.add_trace(go.Bar(x=d["lag"], y=d["acf"], name="autocorrelation",
                             marker_color="#1f77b4", showlegend=first,
                             legendgroup="acf"), row=i, col=1)  # fmt: skip
        for sign in (1.0, -1.0):
            fig.add_trace(
                go.Scatter(x=[0.0, d["lag"][-1]], y=[sign * d["band"]] * 2, mode="lines",
                           line={"color": "#d62728", "dash": "dash", "width": 1},
                           name="±1.96/√N", legendgroup="band",
                           showlegend=first and sign > 0),
                row=i, col=1,
            )  # fmt: skip
        centres = 0.5 * (d["edges"][1:] + d["edges"][:-1]) * k
        fig.add_trace(go.Bar(x=centres, y=d["density"] / k, name="histogram",
                             marker_color="#7f7f7f", showlegend=first,
                             legendgroup="hist"), row=i, col=2)  # fmt: skip
        xs = np.linspace(d["edges"][0], d["edges"][-1], 120)
        sd = d["std"] or 1.0
        pdf = np.exp(-0.5 * ((xs - d["mean"]) / sd) ** 2) / (sd * np.sqrt(2 * np.pi))
        fig.add_trace(go.Scatter(x=xs * k, y=pdf / k, mode="lines", name="normal (same μ, σ)",
                                 line={"color": "#d62728"}, showlegend=first,
                                 legendgroup="normal"), row=i, col=2)  # fmt: skip
        fig.add_trace(go.Scatter(x=d["freq"][1:], y=d["psd"][1:] * k * k, mode="lines",
                                 name="PSD", line={"color": "#2ca02c"}, showlegend=first,
                                 legendgroup="psd"), row=i, col=3)  # fmt: skip
        u = "-" if unit in ("-", "") else unit
        per = "1" if u == "-" else f"1/({u})" if "/" in u else f"1/{u}"
        sq = "1/Hz" if u == "-" else (f"({u})²/Hz" if "/" in u else f"{u}²/Hz")
        fig.update_xaxes(title_text="lag [s]", row=i, col=1)
        fig.update_yaxes(title_text=f"{name} autocorrelation [-]", range=[-1, 1], row=i, col=1)
        fig.update_xaxes(title_text=f"{name} residual [{u}]", row=i, col=2)
        fig.update_yaxes(title_text=f"density [{per}]", row=i, col=2)
        fig.update_xaxes(title_text="frequency [Hz]", row=i, col=3)
        fig.update_yaxes(title_text=f"PSD [{sq}]", type="log", exponentformat="power", row=i,
                         col=3)  # fmt: skip
    fig.update_layout(bargap=0.05)
    return _layout(fig, height=max(320, 300 * n + 100)), out
