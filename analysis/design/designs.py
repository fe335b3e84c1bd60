"""Input-signal designs for test points: multisteps, sweeps and orthogonal multisines.

Each ``design_*`` function takes what a flight-test engineer knows (target mode frequency
[rad/s] or band, amplitude [rad], duration [s], sample rate [Hz], surface rate limit [rad/s],
axes) and returns a frozen :class:`Design` with the sampled command, its energy spectrum, the
half-power band it covers, the relative peak factor, the correlation between axes, the
rate-limit check and warnings (for example when the band misses the mode).
Time steps of multisteps come from the energy spectrum (docs/domain.md section 9; Klein & Morelli,
*Aircraft System Identification*, AIAA 2006, ch. 9): a doublet's spectrum peaks at
omega dt = 2.33, so dt = 2.33 / omega_n; a 3211 covers 0.3/dt .. 2.6/dt, dt = 1.6 / omega_n.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from . import multisine as ms
from .signals import parse_steps, rate_limited, step_sequence, sweep_signal
from .spectrum import (
    EnergySpectrum,
    cross_correlation,
    energy_spectrum,
    half_power_band,
    max_rate,
    peak_frequency,
    relative_peak_factor,
)

__all__ = [
    "DOUBLET_OMEGA_DT",
    "OMEGA_DT",
    "SURFACE_FOR_AXIS",
    "allowed_axes",
    "Design",
    "default_band",
    "design_3211",
    "design_doublet",
    "design_multisine",
    "design_multistep",
    "design_pulse",
    "design_step",
    "design_sweep",
    "shape_peak_omega_dt",
]

#: omega dt at which a doublet's energy spectrum peaks: root of tan(x/2) = x (|U|^2 is
#: 16 A^2 sin^4(omega dt / 2) / omega^2).
DOUBLET_OMEGA_DT = 2.331122370414423

#: Conventional omega_n dt of named multisteps (docs/domain.md sec. 9; Klein & Morelli 2006 ch. 9).
#: A pulse's spectrum peaks at zero frequency and stays above half power up to omega dt = 2.78;
#: its mode is placed at half that edge, omega_n dt = 1.39.
OMEGA_DT: dict[str, float] = {"11": DOUBLET_OMEGA_DT, "3211": 1.6, "1": 1.39}

#: Surface channel for each control axis (ftdb.vocab AXES -> canonical channel names).
SURFACE_FOR_AXIS: dict[str, str] = {
    "pitch": "de",
    "roll": "da",
    "yaw": "dr",
    "flap": "df",
    "thrust": "throttle",
}

_SHAPE_KIND = {"11": "doublet", "3211": "3211", "1": "pulse"}


def default_band(omega_n: float) -> tuple[float, float]:
    """Default design band (omega_n / 3, 3 omega_n) [rad/s] around a mode omega_n [rad/s]."""
    return (omega_n / 3.0, 3.0 * omega_n)


def _surface(axis: str) -> str:
    """The surface channel of a control axis or surface name; an unknown name is a ValueError."""
    if axis in SURFACE_FOR_AXIS:
        return SURFACE_FOR_AXIS[axis]
    if axis not in SURFACE_FOR_AXIS.values():
        raise ValueError(f"unknown axis {axis!r}: use one of {', '.join(allowed_axes())}")
    return axis


def allowed_axes() -> tuple[str, ...]:
    """Control axes and surface channels a design accepts (pitch, ..., de, ...)."""
    return (*SURFACE_FOR_AXIS, *SURFACE_FOR_AXIS.values())


@dataclass(frozen=True, eq=False)
class Design:
    """A designed input: sampled commands and the metrics that judge them.

    ``time`` [s] shape (n,); ``signals`` [rad, or the axis's unit] shape (n, n_axes), deviations
    from trim; ``axes`` canonical surface channel names (``de``, ``da``, ``dr`` ...).
    ``band`` per axis: half-power band (omega_lo, omega_hi) [rad/s] (multisines: of the line
    spectrum over one period); ``peak_omega`` [rad/s];
    ``peak_factor``: relative peak factor per axis over the active part; ``cross_correlation``:
    normalised zero-lag correlation matrix; ``max_rate`` [rad/s] per axis;
    ``rate_limit_ok`` None when no rate limit was given. ``active`` = (first, stop) sample
    indices of the input without the lead/trail trim segments.
    """

    kind: str
    axes: tuple[str, ...]
    time: np.ndarray
    signals: np.ndarray
    sample_rate: float
    amplitude: tuple[float, ...]
    parameters: Mapping[str, Any]
    spectrum: EnergySpectrum
    band: tuple[tuple[float, float], ...]
    peak_omega: tuple[float, ...]
    peak_factor: tuple[float, ...]
    cross_correlation: np.ndarray
    max_rate: tuple[float, ...]
    rate_limit: float | None
    rate_limit_ok: bool | None
    target_omega: float | None
    target_band: tuple[float, float] | None
    warnings: tuple[str, ...]
    active: tuple[int, int] = field(default=(0, 0))

    @property
    def duration(self) -> float:
        """Length of the whole signal [s]."""
        return float(self.time[-1] - self.time[0])

    def signal(self, axis: str) -> np.ndarray:
        """Command of one axis (surface name or control-axis name)."""
        return self.signals[:, self.axes.index(_surface(axis))]

    def padded(self, *, lead: float = 0.0, trail: float = 0.0) -> Design:
        """The same design with ``lead`` / ``trail`` seconds of trim (zero input) added."""
        n0 = int(round(lead * self.sample_rate))
        n1 = int(round(trail * self.sample_rate))
        u = np.vstack(
            [np.zeros((n0, len(self.axes))), self.signals, np.zeros((n1, len(self.axes)))]
        )
        t = np.arange(u.shape[0]) / self.sample_rate
        a0, a1 = self.active
        return replace(self, time=_ro(t), signals=_ro(u), active=(a0 + n0, a1 + n0))

    def to_dict(self, *, include_spectrum: bool = True) -> dict[str, Any]:
        """JSON-serialisable description (SI units; lists for arrays)."""
        d: dict[str, Any] = {
            "kind": self.kind,
            "axes": list(self.axes),
            "sample_rate": self.sample_rate,
            "duration": self.duration,
            "amplitude": list(self.amplitude),
            "parameters": _jsonable(dict(self.parameters)),
            "band": [list(b) for b in self.band],
            "peak_omega": list(self.peak_omega),
            "peak_factor": list(self.peak_factor),
            "cross_correlation": self.cross_correlation.tolist(),
            "max_rate": list(self.max_rate),
            "rate_limit": self.rate_limit,
            "rate_limit_ok": self.rate_limit_ok,
            "target_omega": self.target_omega,
            "target_band": None if self.target_band is None else list(self.target_band),
            "warnings": list(self.warnings),
            "active": list(self.active),
            "time": self.time.tolist(),
            "signals": {a: self.signals[:, j].tolist() for j, a in enumerate(self.axes)},
        }
        if include_spectrum:
            d["spectrum"] = {
                "omega": self.spectrum.omega.tolist(),
                "energy": {a: self.spectrum.energy[:, j].tolist() for j, a in enumerate(self.axes)},
            }
        return d


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return x


def _ro(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _check_common(amplitude: float, sample_rate: float, rate_limit: float | None) -> None:
    if not sample_rate > 0:
        raise ValueError("sample_rate must be > 0 Hz")
    if not amplitude > 0:
        raise ValueError("amplitude must be > 0")
    if rate_limit is not None and not rate_limit > 0:
        raise ValueError("rate_limit must be > 0 rad/s or None")


def _make_design(
    *,
    kind: str,
    axes: Sequence[str],
    u: np.ndarray,
    sample_rate: float,
    amplitude: Sequence[float],
    parameters: dict[str, Any],
    rate_limit: float | None,
    target_omega: float | None,
    target_band: tuple[float, float] | None,
    warnings: list[str],
    lead: float,
    trail: float,
    active: tuple[int, int] | None = None,
    peak_factor: Sequence[float] | None = None,
    band_tolerance: float = 0.0,
    bands: Sequence[tuple[float, float]] | None = None,
) -> Design:
    """Compute the metrics of a sampled design and wrap it in a :class:`Design`.

    ``band_tolerance`` [rad/s]: how far each axis's band edges may fall inside the target band
    (an interleaved multisine axis starts and ends up to one axis spacing inside it).
    ``bands`` replaces the half-power bands of the continuous spectrum (multisines: of the
    line spectrum).
    """
    u = np.asarray(u, dtype=float)
    u = u[:, None] if u.ndim == 1 else u
    axes = tuple(_surface(a) for a in axes)
    a0, a1 = active if active is not None else (0, u.shape[0])
    ua = u[a0:a1]
    spec = energy_spectrum(u, sample_rate)
    if bands is None:
        bands = tuple(half_power_band(spec, j) for j in range(u.shape[1]))
    bands = tuple((float(lo), float(hi)) for lo, hi in bands)
    peaks = tuple(peak_frequency(spec, j) for j in range(u.shape[1]))
    rpf = (
        tuple(float(x) for x in np.atleast_1d(relative_peak_factor(ua)))
        if peak_factor is None
        else tuple(float(x) for x in peak_factor)
    )
    rates = tuple(float(x) for x in max_rate(u, sample_rate))
    ok = None if rate_limit is None else bool(max(rates) <= rate_limit * (1.0 + 1e-9))
    if ok is False:
        warnings.append(
            f"surface rate {max(rates):.3g} rad/s exceeds the rate limit {rate_limit:.3g} rad/s"
        )
    for j, (lo, hi) in enumerate(bands):
        if target_omega is not None and not lo <= target_omega <= hi:
            warnings.append(
                f"{axes[j]}: half-power band {lo:.3g}-{hi:.3g} rad/s misses the mode "
                f"{target_omega:.3g} rad/s"
            )
        tol = band_tolerance + 1e-4 * target_band[1] if target_band is not None else 0.0
        if target_band is not None and (lo > target_band[0] + tol or hi < target_band[1] - tol):
            warnings.append(
                f"{axes[j]}: half-power band {lo:.3g}-{hi:.3g} rad/s does not cover the target "
                f"band {target_band[0]:.3g}-{target_band[1]:.3g} rad/s"
            )
    top = max(hi for _, hi in bands)
    omega_view = min(np.pi * sample_rate, 3.0 * max(top, target_omega or 0.0))
    design = Design(
        kind=kind,
        axes=axes,
        time=_ro(np.arange(u.shape[0]) / sample_rate),
        signals=_ro(u),
        sample_rate=float(sample_rate),
        amplitude=tuple(float(a) for a in amplitude),
        parameters=parameters,
        spectrum=spec.decimated(omega_view),
        band=bands,
        peak_omega=peaks,
        peak_factor=rpf,
        cross_correlation=_ro(cross_correlation(ua)),
        max_rate=rates,
        rate_limit=rate_limit,
        rate_limit_ok=ok,
        target_omega=target_omega,
        target_band=target_band,
        warnings=tuple(warnings),
        active=(a0, a1),
    )
    return design.padded(lead=lead, trail=trail) if lead or trail else design


def shape_peak_omega_dt(steps: str | Sequence[tuple[float, float]]) -> float:
    """omega dt at which the energy spectrum of a multistep shape peaks (numerically).

    Computed from the spectrum of the unit shape sampled at 200 samples per dt.
    """
    seq = parse_steps(steps)
    u = step_sequence(seq, dt=1.0, amplitude=1.0, sample_rate=200.0)
    return peak_frequency(energy_spectrum(u, 200.0))


def _mode(
    omega_n: float | None, band: tuple[float, float] | None
) -> tuple[float | None, tuple[float, float] | None]:
    if band is not None:
        lo, hi = float(band[0]), float(band[1])
        if not 0 < lo < hi:
            raise ValueError("band must be (omega_lo, omega_hi) with 0 < lo < hi [rad/s]")
        band = (lo, hi)
    if omega_n is not None and not omega_n > 0:
        raise ValueError("omega_n must be > 0 rad/s")
    return (None if omega_n is None else float(omega_n)), band


def _band_or_default(
    omega_n: float | None, band: tuple[float, float] | None
) -> tuple[float, float]:
    """``band`` [rad/s], else :func:`default_band` of ``omega_n``; ValueError without either."""
    if band is not None:
        return band
    if omega_n is None:
        raise ValueError("give omega_n or band")
    return default_band(omega_n)


def design_multistep(
    steps: str | Sequence[tuple[float, float]],
    *,
    amplitude: float,
    sample_rate: float,
    omega_n: float | None = None,
    band: tuple[float, float] | None = None,
    dt: float | None = None,
    omega_dt: float | None = None,
    axis: str = "de",
    rate_limit: float | None = None,
    lead: float = 0.0,
    trail: float = 0.0,
) -> Design:
    """A multistep input (any step sequence) on one axis.

    ``steps``: digit notation (``"3211"``, ``"11"`` doublet, ``"1"`` pulse, ``"2121"`` ...) or
    ((level, length_in_dt), ...). The time step dt [s] is ``dt`` if given, else
    ``omega_dt / omega_n`` where ``omega_dt`` defaults to the conventional value of the shape
    (:data:`OMEGA_DT`) or to the omega dt of the shape's spectrum peak; ``band`` (rad/s) stands
    for omega_n = sqrt(lo hi) when ``omega_n`` is not given. dt is rounded to whole samples.
    With ``rate_limit`` [rad/s] the steps become ramps at that rate (a realisable command).
    ``lead`` / ``trail`` [s] add trim segments before and after.
    """
    _check_common(amplitude, sample_rate, rate_limit)
    omega_n, band = _mode(omega_n, band)
    seq = parse_steps(steps)
    key = steps.replace("-", "").replace(" ", "") if isinstance(steps, str) else None
    warnings: list[str] = []
    if omega_n is None and band is not None:
        omega_n = float(np.sqrt(band[0] * band[1]))
    if dt is None:
        if omega_n is None:
            raise ValueError("give dt, omega_n or band")
        if omega_dt is None:
            omega_dt = OMEGA_DT.get(key or "") or shape_peak_omega_dt(seq)
        dt = omega_dt / omega_n
    n = max(1, int(round(dt * sample_rate)))
    if abs(n / sample_rate - dt) > 0.05 * dt:
        warnings.append(f"dt {dt:.4g} s rounded to {n / sample_rate:.4g} s by the sample rate")
    dt_used = n / sample_rate
    u = step_sequence(seq, dt=dt_used, amplitude=amplitude, sample_rate=sample_rate)
    params: dict[str, Any] = {
        "steps": [list(s) for s in seq],
        "dt": dt_used,
        "dt_requested": float(dt),
    }
    if omega_n is not None:
        params["omega_n_dt"] = omega_n * dt_used
    if rate_limit is not None:
        u = rate_limited(u, rate_limit=rate_limit, sample_rate=sample_rate)
        jumps = np.abs(np.diff([0.0] + [lv for lv, _ in seq] + [0.0])) * amplitude
        ramp = float(jumps.max() / rate_limit)
        params["ramp_time"] = ramp
        if ramp > 0.25 * dt_used:
            warnings.append(
                f"rate limit stretches each step by up to {ramp:.3g} s (> dt/4 = "
                f"{0.25 * dt_used:.3g} s): the spectrum shifts; use a smaller amplitude or a "
                "longer dt"
            )
    kind = _SHAPE_KIND.get(key or "", "multistep")
    return _make_design(
        kind=kind,
        axes=(axis,),
        u=u,
        sample_rate=sample_rate,
        amplitude=(amplitude,),
        parameters=params,
        rate_limit=rate_limit,
        target_omega=omega_n,
        target_band=band,
        warnings=warnings,
        lead=lead,
        trail=trail,
    )


def design_doublet(**kwargs: Any) -> Design:
    """Doublet (+A dt, -A dt), dt = 2.33 / omega_n by default; see :func:`design_multistep`."""
    return design_multistep("11", **kwargs)


def design_3211(**kwargs: Any) -> Design:
    """3211 (+A 3dt, -A 2dt, +A dt, -A dt), dt = 1.6 / omega_n; see :func:`design_multistep`."""
    return design_multistep("3211", **kwargs)


def design_pulse(**kwargs: Any) -> Design:
    """Pulse (+A for dt), dt = 1.39 / omega_n by default. Keywords: :func:`design_multistep`."""
    return design_multistep("1", **kwargs)


def design_step(
    *,
    amplitude: float,
    duration: float,
    sample_rate: float,
    omega_n: float | None = None,
    axis: str = "de",
    rate_limit: float | None = None,
    lead: float = 0.0,
) -> Design:
    """Step of ``amplitude`` held for ``duration`` [s] (the input stays on; no return to trim).

    Its energy sits below about 2.8 / duration rad/s, so the mode check mostly warns: a step
    is a trim-change or response test, not an identification input.
    """
    _check_common(amplitude, sample_rate, rate_limit)
    omega_n, _ = _mode(omega_n, None)
    n = max(1, int(round(duration * sample_rate)))
    u = np.full(n + 1, float(amplitude))
    u[0] = 0.0
    params: dict[str, Any] = {"duration": n / sample_rate}
    if rate_limit is not None:
        u = rate_limited(u, rate_limit=rate_limit, sample_rate=sample_rate)
        params["ramp_time"] = amplitude / rate_limit
    return _make_design(
        kind="step",
        axes=(axis,),
        u=u,
        sample_rate=sample_rate,
        amplitude=(amplitude,),
        parameters=params,
        rate_limit=rate_limit,
        target_omega=omega_n,
        target_band=None,
        warnings=[],
        lead=lead,
        trail=0.0,
    )


def design_sweep(
    *,
    amplitude: float,
    duration: float,
    sample_rate: float,
    omega_n: float | None = None,
    band: tuple[float, float] | None = None,
    kind: str = "linear",
    fade_in: float | None = None,
    fade_out: float | None = None,
    axis: str = "de",
    rate_limit: float | None = None,
    lead: float = 0.0,
    trail: float = 0.0,
) -> Design:
    """Frequency sweep from band[0] to band[1] [rad/s] (default :func:`default_band` of omega_n).

    ``kind`` "linear" or "exponential" (Klein & Morelli 2006, sec. 9.3). ``fade_in`` and
    ``fade_out`` [s] (default: one period of the lowest frequency, at most 10% of the duration,
    and 5% of the duration) are
    raised-cosine ramps so the sweep starts and ends at zero.
    """
    _check_common(amplitude, sample_rate, rate_limit)
    omega_n, band = _mode(omega_n, band)
    band = _band_or_default(omega_n, band)
    lo, hi = band
    if hi >= np.pi * sample_rate:
        raise ValueError("band reaches the Nyquist frequency; raise the sample rate")
    fi = min(2.0 * np.pi / lo, 0.1 * duration) if fade_in is None else float(fade_in)
    fo = 0.05 * duration if fade_out is None else float(fade_out)
    if fi + fo > duration:
        raise ValueError("fade_in + fade_out exceed the duration")
    _, u = sweep_signal(
        omega0=lo,
        omega1=hi,
        duration=duration,
        amplitude=amplitude,
        sample_rate=sample_rate,
        kind=kind,
        fade_in=fi,
        fade_out=fo,
    )
    warnings: list[str] = []
    if duration < 2 * 2.0 * np.pi / lo:
        warnings.append(
            f"duration {duration:.3g} s is shorter than two periods of the lowest frequency"
        )
    params = {"sweep": kind, "omega0": lo, "omega1": hi, "fade_in": fi, "fade_out": fo}
    design = _make_design(
        kind="sweep",
        axes=(axis,),
        u=u,
        sample_rate=sample_rate,
        amplitude=(amplitude,),
        parameters=params,
        rate_limit=rate_limit,
        target_omega=omega_n,
        target_band=None,
        warnings=warnings,
        lead=lead,
        trail=trail,
    )
    if kind == "exponential" and any("misses the mode" in w for w in design.warnings):
        hint = (
            "an exponential sweep spends most time, so energy, at its low end; a linear sweep "
            "spreads it evenly"
        )
        design = replace(design, warnings=(*design.warnings, hint))
    return design


def design_multisine(
    *,
    axes: Sequence[str],
    amplitude: float | Sequence[float],
    duration: float,
    sample_rate: float,
    omega_n: float | None = None,
    band: tuple[float, float] | None = None,
    rate_limit: float | None = None,
    optimise: bool = True,
    n_starts: int = 4,
    seed: int = 0,
    lead: float = 0.0,
    trail: float = 0.0,
) -> Design:
    """Mutually orthogonal Schroeder-phased multisines on several axes at once.

    The period T = ``duration`` [s] (rounded to whole samples) sets the harmonic spacing
    2 pi / T; the harmonics inside ``band`` [rad/s] (default :func:`default_band` of
    ``omega_n``) are dealt out in turn to the axes, so the inputs are orthogonal over T.
    Phases: Schroeder, then optimised for a low relative peak factor (``optimise``), then
    shifted in time so every axis starts and ends at zero. ``amplitude`` [rad]: the peak
    deflection max |u| of each axis (one value or one per axis). Klein & Morelli (2006), 9.4.
    """
    omega_n, band = _mode(omega_n, band)
    axes = tuple(axes)
    amps = np.broadcast_to(np.asarray(amplitude, dtype=float), (len(axes),)).copy()
    for a in amps:
        _check_common(float(a), sample_rate, rate_limit)
    band = _band_or_default(omega_n, band)
    n = int(round(duration * sample_rate))
    period = n / sample_rate
    w0 = 2.0 * np.pi / period
    k_min = max(1, int(np.ceil(band[0] / w0 - 1e-9)))
    k_max = int(np.floor(band[1] / w0 + 1e-9))
    if k_max >= n / 2:
        raise ValueError("band reaches the Nyquist frequency; raise the sample rate")
    if k_max - k_min + 1 < len(axes):
        raise ValueError(
            f"band {band[0]:.3g}-{band[1]:.3g} rad/s holds {max(0, k_max - k_min + 1)} "
            f"harmonics of 2 pi / {period:.3g} s for {len(axes)} axes: lengthen the duration"
        )
    harmonics = ms.allocate_harmonics(len(axes), k_min, k_max)
    warnings: list[str] = []
    t = np.arange(n + 1) / sample_rate
    u = np.zeros((n + 1, len(axes)))
    phases_out, rpf, rpf_s = [], [], []
    for j, ks in enumerate(harmonics):
        if ks.size < 4:
            warnings.append(f"{_surface(axes[j])}: only {ks.size} harmonics in the band")
        a_k = np.ones(ks.size)
        schroeder = ms.zero_start_phases(ks, a_k, ms.schroeder_phases(a_k), period)
        r0 = relative_peak_factor(ms.multisine_signal(t[:n], ks, a_k, schroeder, period))
        if optimise:
            res = ms.optimise_phases(ks, a_k, n_grid=n, n_starts=n_starts, seed=seed + j)
            phases = ms.zero_start_phases(ks, a_k, res.phases, period)
        else:
            phases = schroeder
        uj = ms.multisine_signal(t, ks, a_k, phases, period)
        scale = amps[j] / np.max(np.abs(uj))
        u[:, j] = uj * scale
        u[0, j] = u[n, j] = 0.0
        phases_out.append(phases)
        rpf.append(float(relative_peak_factor(u[:n, j])))
        rpf_s.append(float(r0))
    params: dict[str, Any] = {
        "period": period,
        "omega_0": w0,
        "harmonics": [h.tolist() for h in harmonics],
        "frequencies": [(h * w0).tolist() for h in harmonics],
        "phases": [p.tolist() for p in phases_out],
        "component_amplitudes": [
            (amps[j] / np.max(np.abs(ms.multisine_signal(t, h, np.ones(h.size), p, period))))
            for j, (h, p) in enumerate(zip(harmonics, phases_out, strict=True))
        ],
        "peak_factor_schroeder": rpf_s,
        "optimised": optimise,
    }
    return _make_design(
        kind="multisine",
        axes=axes,
        u=u,
        sample_rate=sample_rate,
        amplitude=tuple(amps),
        parameters=params,
        rate_limit=rate_limit,
        target_omega=omega_n,
        target_band=band,
        warnings=warnings,
        lead=lead,
        trail=trail,
        active=(0, n),
        peak_factor=rpf,
        band_tolerance=len(axes) * w0,
        bands=_line_bands(u[:n], sample_rate),
    )


def _line_bands(u: np.ndarray, sample_rate: float) -> list[tuple[float, float]]:
    """Half-power band of the line spectrum of one period (FFT bins, no padding) per axis."""
    n = u.shape[0]
    e = np.abs(np.fft.rfft(u, axis=0)) ** 2
    omega = 2.0 * np.pi * np.fft.rfftfreq(n, d=1.0 / sample_rate)
    out = []
    for j in range(u.shape[1]):
        above = np.flatnonzero(e[:, j] >= 0.5 * e[:, j].max())
        out.append((float(omega[above[0]]), float(omega[above[-1]])))
    return out
