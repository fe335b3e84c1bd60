"""`ftdb design`: input-signal design for test points (thin layer over analysis.design).

Units are SI throughout: amplitude [rad], frequencies [rad/s], rate limit [rad/s], times [s],
sample rate [Hz]. ``--json`` prints the design (without its spectrum); ``--out`` writes the
CSV for an excitation system; ``--figure`` an HTML plot; ``--save`` stores it in the catalog
(``--test-point`` attaches it); ``--aircraft`` with ``--vtas``/``--altitude`` predicts the
response and the expected Cramer-Rao bounds from the aircraft's predicted derivatives.
``--aircraft`` without them is refused unless ``--save`` (then the design is stored for the
aircraft without a prediction); an unknown ``--axis`` is refused (exit 2).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from pathlib import Path
from typing import Any

import typer

from app.cli.common import (
    JSON_OPTION,
    CliError,
    UsageError,
    parse_key_values,
    print_json,
    print_table,
)

app = typer.Typer(help="Design input signals (SI units: rad, rad/s, s, Hz).", no_args_is_help=True)

# Options shared by every command -------------------------------------------------------
AMPLITUDE = typer.Option(..., "--amplitude", "-A", help="Peak deflection [rad].")
SAMPLE_RATE = typer.Option(50.0, "--sample-rate", help="Sample rate of the command [Hz].")
OMEGA_N = typer.Option(None, "--omega-n", help="Target mode natural frequency [rad/s].")
BAND = typer.Option(None, "--band", help="Target band 'LO,HI' [rad/s].")
AXIS = typer.Option("de", "--axis", help="Surface (de, da, dr, ...) or axis (pitch, roll, yaw).")
RATE_LIMIT = typer.Option(None, "--rate-limit", help="Surface rate limit [rad/s].")
LEAD = typer.Option(0.0, "--lead", help="Trim before the input [s].")
TRAIL = typer.Option(0.0, "--trail", help="Trim after the input [s].")
OUT = typer.Option(None, "--out", help="Write time and commands as CSV to FILE.")
FIGURE = typer.Option(None, "--figure", help="Write a plotly HTML figure to FILE.")
SAVE = typer.Option(None, "--save", help="Store the design in the catalog under NAME.")
TEST_POINT = typer.Option(None, "--test-point", help="Attach the saved design (id or name).")
CAMPAIGN = typer.Option(None, "--campaign", help="Campaign of a test point given by name.")
AIRCRAFT = typer.Option(None, "--aircraft", help="Aircraft (catalog) for prediction / --save.")
CONFIG = typer.Option(None, "--configuration", help="Configuration of the aircraft.")
VTAS = typer.Option(None, "--vtas", help="True airspeed for the prediction [m/s].")
ALTITUDE = typer.Option(None, "--altitude", help="Pressure altitude for the prediction [m].")
LIMIT = typer.Option(None, "--limit", help="Excursion limit OUTPUT=VALUE (rad, 1), repeatable.")


def _band(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    try:
        lo, hi = (float(x) for x in text.split(","))
    except ValueError:
        raise CliError(f"--band expects LO,HI in rad/s, got {text!r}") from None
    return (lo, hi)


def _predicts(opts: dict[str, Any]) -> bool:
    """Whether the options ask for a prediction; inconsistent prediction options are a
    UsageError (``--aircraft`` alone is allowed only with ``--save``, which stores the design
    for the aircraft without predicting)."""
    has_ac, vtas, alt = opts["aircraft"] is not None, opts["vtas"], opts["altitude"]
    if (vtas is None) != (alt is None):
        raise UsageError("prediction needs both --vtas [m/s] and --altitude [m] (with --aircraft)")
    if vtas is not None and not has_ac:
        raise UsageError("--vtas/--altitude predict the response of --aircraft NAME: add it")
    if vtas is not None and vtas <= 0:
        raise UsageError(f"--vtas must be > 0 m/s, got {vtas:g}")
    if has_ac and vtas is None and opts["save"] is None:
        raise UsageError(
            "--aircraft predicts the response: add --vtas [m/s] and --altitude [m] "
            "(or --save NAME to store the design for the aircraft without a prediction)"
        )
    if vtas is None and (opts["limit"] or opts["configuration"] is not None):
        raise UsageError("--limit and --configuration apply to a prediction: add --aircraft, "
                         "--vtas and --altitude")  # fmt: skip
    return vtas is not None


# analysis.design.allowed_axes(), known here so that a bad --axis is refused before numpy
# loads (tests/test_cli_fast.py checks that the two agree).
AXES: tuple[str, ...] = (
    *("pitch", "roll", "yaw", "flap", "thrust"),
    *("de", "da", "dr", "df", "throttle"),
)


def _check_axes(kw: dict[str, Any]) -> None:
    """An unknown --axis/--axes value is a UsageError listing the allowed names."""
    if "axis" in kw:
        names = [kw["axis"]]
    else:
        names = [a.strip() for a in str(kw.get("axes", "")).split(",")]
    bad = [a for a in names if a and a not in AXES]
    if bad:
        opt = "--axis" if "axis" in kw else "--axes"
        raise UsageError(f"{opt} {bad[0]!r} is not an axis: use one of {', '.join(AXES)}")


def _output(design: Any, opts: dict[str, Any]) -> None:
    """Apply the output options to one design: predict, write CSV and figure, save, print."""
    from analysis.design import assess, model_from_aircraft, to_csv

    assessment = None
    cat = None
    if _predicts(opts):
        from analysis.jobs.design import aircraft_definition
        from app.cli.common import open_catalog

        cat = open_catalog()
        definition = aircraft_definition(cat, opts["aircraft"])
        models = [
            model_from_aircraft(definition, axis=ax, vtas=opts["vtas"], altitude=opts["altitude"],
                                configuration=opts["configuration"])
            for ax in ("longitudinal", "lateral")
        ]  # fmt: skip
        limits = {k: float(v) for k, v in parse_key_values(opts["limit"], "--limit").items()}
        assessment = assess(design, models, limits=limits)
    if opts["out"] is not None:
        to_csv(design, opts["out"])
    if opts["figure"] is not None:
        from analysis.design import design_figure

        design_figure(design).write_html(str(opts["figure"]), include_plotlyjs=True)
    design_id = None
    if opts["save"] is not None:
        from analysis.jobs.design import save_design
        from app.cli.common import open_catalog

        cat = cat or open_catalog()
        design_id = save_design(
            cat, design, name=opts["save"], aircraft=opts["aircraft"], assessment=assessment,
            test_point=opts["test_point"], campaign=opts["campaign"],
        )  # fmt: skip
    elif opts["test_point"] is not None:
        raise CliError("--test-point needs --save NAME")
    if opts["as_json"]:
        data = design.to_dict(include_spectrum=False)
        if assessment is not None:
            data["assessment"] = assessment.to_dict()
        data["id"] = design_id
        print_json(data)
        return
    rows = [
        {
            "axis": a,
            "band lo (rad/s)": design.band[j][0],
            "band hi (rad/s)": design.band[j][1],
            "peak (rad/s)": design.peak_omega[j],
            "RPF": design.peak_factor[j],
            "max rate (rad/s)": design.max_rate[j],
        }
        for j, a in enumerate(design.axes)
    ]
    params = {k: v for k, v in design.parameters.items() if not isinstance(v, list | dict)}
    title = f"{design.kind} design, {design.duration:.4g} s at {design.sample_rate:g} Hz"
    print_table(rows, title=title)
    if params:
        typer.echo("  " + ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                                     for k, v in params.items()))  # fmt: skip
    if assessment is not None:
        peak = assessment.response.peak
        typer.echo("predicted peaks: " + ", ".join(f"{k}={v:.4g}" for k, v in peak.items()))
        for axis, b in assessment.bounds.items():
            txt = ", ".join(f"{p}={s:.3g}" for p, s in b.as_dict().items())
            typer.echo(f"expected CRB ({axis}): {txt}")
        for w in assessment.response.warnings:
            typer.echo(f"warning: {w}")
    for w in design.warnings:
        typer.echo(f"warning: {w}")
    if design_id is not None:
        typer.echo(f"saved input design {design_id}")


def _output_options(
    as_json: bool = JSON_OPTION,
    out: Path = OUT,
    figure: Path = FIGURE,
    save: str = SAVE,
    test_point: str = TEST_POINT,
    campaign: str = CAMPAIGN,
    aircraft: str = AIRCRAFT,
    configuration: str = CONFIG,
    vtas: float = VTAS,
    altitude: float = ALTITUDE,
    limit: list[str] = LIMIT,
) -> None:
    """Signature template: the output options every design command takes after its own."""


_OUTPUT_PARAMS = tuple(inspect.signature(_output_options, eval_str=True).parameters.values())


def _command(
    name: str, *, doc: str | None = None, bound: dict[str, Any] | None = None
) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Register ``build`` (design options -> Design) as ``ftdb design NAME``.

    The command takes ``build``'s options (less those fixed in ``bound``) followed by the
    output options of :func:`_output_options`; a ValueError from the design is a CLI error.
    """
    bound = bound or {}

    def register(build: Callable[..., Any]) -> Callable[..., Any]:
        sig = inspect.signature(build, eval_str=True)
        own = [p for n, p in sig.parameters.items() if n not in bound]
        params = [*own, *_OUTPUT_PARAMS]

        def command(**kw: Any) -> None:
            opts = {p.name: kw.pop(p.name) for p in _OUTPUT_PARAMS}
            _check_axes(kw)
            _predicts(opts)
            try:
                design = build(**bound, **kw)
            except ValueError as exc:
                raise CliError(str(exc)) from None
            _output(design, opts)

        command.__signature__ = sig.replace(parameters=params, return_annotation=None)
        command.__annotations__ = {p.name: p.annotation for p in params}
        command.__doc__ = doc or build.__doc__
        app.command(name)(command)
        return build

    return register


def _multistep(
    steps: str = typer.Argument(..., help="Step notation, e.g. 3211, 2-1-1, 121."),
    amplitude: float = AMPLITUDE,
    omega_n: float = OMEGA_N,
    band: str = BAND,
    dt: float = typer.Option(None, "--dt", help="Time step [s] (default from the mode)."),
    sample_rate: float = SAMPLE_RATE,
    axis: str = AXIS,
    rate_limit: float = RATE_LIMIT,
    lead: float = LEAD,
    trail: float = TRAIL,
) -> Any:
    """Any multistep: digits give step lengths in dt with alternating signs."""
    kw = dict(locals())
    kw["band"] = _band(band)  # before the import: a bad --band is refused at once
    from analysis.design import design_multistep

    return design_multistep(kw.pop("steps"), **kw)


for _name, _steps, _doc in (
    ("doublet", "11", "Doublet (+A dt, -A dt); dt = 2.33 / omega_n."),
    ("3211", "3211", "3211 multistep (+A 3dt, -A 2dt, +A dt, -A dt)."),
    ("pulse", "1", "Pulse (+A for dt); dt = 1.39 / omega_n."),
):
    _command(_name, doc=_doc, bound={"steps": _steps})(_multistep)
_command("multistep")(_multistep)


@_command("step")
def _step(
    amplitude: float = AMPLITUDE,
    duration: float = typer.Option(..., "--duration", help="Time the step is held [s]."),
    omega_n: float = OMEGA_N,
    sample_rate: float = SAMPLE_RATE,
    axis: str = AXIS,
    rate_limit: float = RATE_LIMIT,
    lead: float = LEAD,
) -> Any:
    """Step held for --duration (no return to trim)."""
    kw = dict(locals())
    from analysis.design import design_step

    return design_step(**kw)


@_command("sweep")
def _sweep(
    amplitude: float = AMPLITUDE,
    duration: float = typer.Option(..., "--duration", help="Sweep length [s]."),
    omega_n: float = OMEGA_N,
    band: str = BAND,
    kind: str = typer.Option("linear", "--kind", help="linear or exponential."),
    fade_in: float = typer.Option(None, "--fade-in", help="Fade-in [s]."),
    fade_out: float = typer.Option(None, "--fade-out", help="Fade-out [s]."),
    sample_rate: float = SAMPLE_RATE,
    axis: str = AXIS,
    rate_limit: float = RATE_LIMIT,
    lead: float = LEAD,
    trail: float = TRAIL,
) -> Any:
    """Frequency sweep over --band (default omega_n/3 .. 3 omega_n) with fades."""
    kw = dict(locals())
    kw["band"] = _band(band)  # before the import: a bad --band is refused at once
    from analysis.design import design_sweep

    return design_sweep(**kw)


@_command("multisine")
def _multisine(
    axes: str = typer.Option("de,da,dr", "--axes", help="Comma-separated surfaces or axes."),
    amplitude: str = typer.Option(..., "--amplitude", "-A", help="Peak [rad], one or per axis."),
    duration: float = typer.Option(..., "--duration", help="Period T [s]."),
    omega_n: float = OMEGA_N,
    band: str = BAND,
    sample_rate: float = SAMPLE_RATE,
    rate_limit: float = RATE_LIMIT,
    optimise: bool = typer.Option(True, "--optimise/--schroeder", help="Optimise phases."),
    seed: int = typer.Option(0, "--seed", help="Seed of the random phase starts."),
    lead: float = LEAD,
    trail: float = TRAIL,
) -> Any:
    """Orthogonal Schroeder-phased multisines on several axes at once."""
    kw = dict(locals())
    kw["band"] = _band(band)  # before the import: a bad --band is refused at once
    from analysis.design import design_multisine

    kw["axes"] = tuple(a.strip() for a in axes.split(",") if a.strip())
    try:
        amps = [float(x) for x in amplitude.split(",")]
    except ValueError:
        raise CliError(f"--amplitude expects rad values, got {amplitude!r}") from None
    kw["amplitude"] = amps[0] if len(amps) == 1 else amps
    return design_multisine(**kw)
