"""`ftdb analyze`: run estimators on catalog maneuvers and record the runs."""

from __future__ import annotations

import importlib.util
import sys
import time
from pathlib import Path
from typing import Any

import typer

from app.cli.common import (
    JSON_OPTION,
    CliError,
    UsageError,
    emit,
    open_catalog,
    parse_fixed_values,
    print_json,
    split_names,
)

app = typer.Typer(
    help="Estimate from catalog maneuvers (drag polars, derivatives); each run is recorded."
)


def _bands(text: str | None) -> float | list[tuple[float, float]] | None:
    """'0.05' (band width) or '0.4:0.5,0.5:0.6' (explicit bands) or None (one band)."""
    if not text:
        return None
    try:
        if ":" not in text:
            return float(text)
        out = []
        for part in text.split(","):
            lo, _, hi = part.partition(":")
            out.append((float(lo), float(hi)))
        return out
    except ValueError as exc:
        raise UsageError(f"--bands {text!r}: use a width (0.05) or LO:HI,LO:HI") from exc


@app.command("polar")
def polar(
    maneuvers: str = typer.Option(
        ...,
        "--maneuvers",
        "-m",
        help="Maneuver ids ('3,5,7-9') or a query ('type=roller_coaster,windup_turn "
        "aircraft=NAME mach=0.5:0.6 config.name=clean').",
    ),
    method: str = typer.Option("direct", "--method", help="direct or model (output error)."),
    bands: str = typer.Option(
        None, "--bands", help="Mach bands: a width (0.05) or LO:HI,LO:HI; default one band."
    ),
    thrust_uncertainty: float = typer.Option(
        None,
        "--thrust-uncertainty",
        help="1-sigma thrust uncertainty (fraction); default the aircraft table's.",
    ),
    no_compat: bool = typer.Option(
        False, "--no-compat", help="Do not apply the record's compatibility corrections."
    ),
    min_qbar: float = typer.Option(None, "--min-qbar", help="Least qbar [Pa] (default 1000)."),
    max_beta: float = typer.Option(
        None, "--max-beta", help="Largest |beta| [rad] (default 0.0524)."
    ),
    max_p: float = typer.Option(None, "--max-p", help="Largest |p| [rad/s] (default 0.349)."),
    max_q: float = typer.Option(None, "--max-q", help="Largest |q| [rad/s] (default 0.262)."),
    max_r: float = typer.Option(None, "--max-r", help="Largest |r| [rad/s] (default 0.262)."),
    outlier_sigma: float = typer.Option(
        None, "--outlier-sigma", help="CD residual outlier limit [robust sigmas] (default 4)."
    ),
    min_samples: int = typer.Option(
        None, "--min-samples", help="Usable samples per band (default 50)."
    ),
    min_cl_range: float = typer.Option(
        None, "--min-cl-range", help="CL spread per band (default 0.15)."
    ),
    as_json: bool = JSON_OPTION,
) -> None:
    """Drag polar CD = CD0 + k CL^2 per Mach band; records a run, its polars, CL-CD points.

    The sample criteria (--min-qbar ...) reject samples; the result counts them per reason."""
    if method not in POLAR_METHODS:
        raise UsageError(f"--method must be one of {', '.join(POLAR_METHODS)}, not {method!r}")
    polar_bands = _bands(bands)
    from analysis.jobs.polar import run_polar
    from analysis.polar import FilterCriteria

    try:
        criteria = FilterCriteria().replace(
            min_qbar=min_qbar, max_beta=max_beta, max_p=max_p, max_q=max_q, max_r=max_r,
            outlier_sigma=outlier_sigma, min_samples=min_samples, min_cl_range=min_cl_range,
        )  # fmt: skip
    except ValueError as exc:
        raise UsageError(f"{exc} (option --{str(exc).split()[2].replace('_', '-')})") from None
    res = run_polar(
        open_catalog(), maneuvers, method=method, bands=polar_bands, criteria=criteria,
        thrust_uncertainty=thrust_uncertainty, use_compatibility=not no_compat,
    )  # fmt: skip
    if as_json:
        print_json(res.to_dict())
        return
    rows = [
        {
            "mach": f"{b['mach_lo']:.3f}-{b['mach_hi']:.3f}",
            "n": b["n_samples"],
            "CL range": f"{b['cl_min']:.3f}-{b['cl_max']:.3f}",
            "CD0": b["cd0"],
            "CD0 sd": b["cd0_total_se"],
            "k": b["k"],
            "k sd": b["k_total_se"],
            "e": b["e"],
            "e sd": b["e_total_se"],
            "L/D max": b["ld_max"],
            "CL(L/D max)": b["cl_ld_max"],
        }
        for b in res.bands
    ]
    emit(rows, False, title=f"run {res.run_id}: drag polar ({method}), maneuvers "
                            f"{', '.join(map(str, res.maneuver_ids))}")  # fmt: skip
    typer.echo("sd: 1-sigma, statistical and thrust uncertainty combined")
    rej = res.rejections
    why = ", ".join(f"{k} {v}" for k, v in rej.get("by_reason", {}).items() if v) or "none"
    typer.echo(f"samples: {rej.get('samples')}, rejected {rej.get('rejected')} ({why})")
    for msg in res.skipped:
        typer.echo(f"skipped: {msg}")


def _fixed(text: str | None) -> dict[str, float]:
    return parse_fixed_values(text, "Cmadot=-7.3")


MANEUVERS_OPTION = typer.Option(
    ...,
    "--maneuvers",
    "-m",
    help="Maneuver ids ('3,5,7-9') or a query ('type=short_period aircraft=NAME').",
)
MODEL_OPTION = typer.Option(
    "short_period",
    "--model",
    help="A model file FILE.toml (docs/models.md) or a registered model: short_period, "
    "lateral, longitudinal, or one registered with analysis.estimation.register_model "
    "(see --plugin).",
)
METHOD_HELP = (
    "oe (output error), ee (equation error), swr (stepwise regression), fem (filter error), "
    "soe (stabilised output error)."
)
OUTPUTS_OPTION = typer.Option(
    None, "--outputs", help="Model outputs, e.g. 'alpha,q,az' (default: states + recorded accels)."
)
BIASES_OPTION = typer.Option(
    None, "--biases", help="Outputs with an estimated bias, e.g. 'q,az' (model default)."
)
ABSENT_OPTION = typer.Option(
    None, "--absent", help="Derivatives left out of the model, e.g. 'CYp,CYda'."
)
FIX_OPTION = typer.Option(None, "--fix", help="Derivatives held fixed, e.g. 'Cmadot=-7.3'.")
CORRECTED_OPTION = typer.Option(
    True,
    "--corrected/--raw",
    help="Apply the compatibility check's sensor biases and scale factors (default) or use the "
    "raw channels; the run records which were applied.",
)
NO_COMPAT_OPTION = typer.Option(False, "--no-compat", hidden=True, help="Same as --raw.")
MOMENT_BIASES_OPTION = typer.Option(
    None,
    "--moment-biases",
    help="Constant terms estimated per maneuver (output error), e.g. 'Cl0,Cn0', or 'none' to "
    "share them over the maneuvers (default: the job's, Cl0,Cn0 for lateral oe).",
)
PLUGIN_OPTION = typer.Option(
    None, "--plugin", help="Python module to import first (registers user models); repeatable."
)
START_OPTION = typer.Option(
    None,
    "--start",
    help="Start values: ee (equation error), predicted (the aircraft's [predicted]), run:ID (a "
    "run's estimates) or a TOML/JSON file of name = value (default: ee where the model has "
    "that form, else predicted).",
)
X0_OPTION = typer.Option(
    None,
    "--x0",
    help="Initial states: estimate, first (fixed at the first sample), smoothed (fixed at the "
    "smoothed first sample) or per state, e.g. 'alpha=0.05,q=first' (others estimated); oe, soe "
    "(default: estimated, soe: fixed at the data).",
)
MAX_ITER_OPTION = typer.Option(
    None,
    "--max-iter",
    help="Iteration limit (oe, soe, fem; default 50 for oe and soe, 30 for fem).",
)
TOL_OPTION = typer.Option(
    None,
    "--tol",
    help="Convergence: relative change of the cost (oe, soe, fem; default 1e-4 for oe and soe, "
    "1e-6 for fem).",
)
GAIN_OPTION = typer.Option(
    None,
    "--gain",
    help="soe stabilisation gain K [1/s]: one value or per state, 'alpha=3,q=5' (default 5).",
)
INTERPOLATION_OPTION = typer.Option(
    None,
    "--interpolation",
    help="Inputs between samples: linear (default), cubic or hold (oe, soe).",
)
NOISE_OPTION = typer.Option(
    None,
    "--noise",
    help="Output noise: diagonal (default) or full R estimated (oe, soe), or a fixed 1-sigma "
    "per output in SI, 'alpha=0.002,q=0.002' (fem).",
)
FORCE_OPTION = typer.Option(
    False, "--force", help="Run a model on maneuvers it does not fit (type, axis, inputs)."
)


# The jobs' method names, known here so that a bad --method is refused before the estimators
# load (tests/test_cli_fast.py checks them against analysis.jobs).
DERIVATIVE_METHODS: tuple[str, ...] = ("oe", "ee", "swr", "fem", "soe")
POLAR_METHODS: tuple[str, ...] = ("direct", "model")


def builtin_models() -> list[str]:
    """Names of the shipped model files (analysis/estimation/models/builtin/*.toml), found
    without importing the estimation package."""
    spec = importlib.util.find_spec("analysis")
    roots = list(spec.submodule_search_locations or []) if spec else []
    folder = [Path(r) / "estimation" / "models" / "builtin" for r in roots]
    return sorted(p.stem for f in folder for p in f.glob("*.toml"))


def _known_models() -> list[str]:
    """The shipped models, and those registered in this process already (an in-process
    caller's ``register_model``), without importing the registry when it is not loaded."""
    registry = sys.modules.get("analysis.estimation.models.base")
    return sorted({*builtin_models(), *(registry.available_models() if registry else ())})


def _precheck(method: str, model: str, plugin: list[str] | None) -> None:
    """Refuse a --method or --model that cannot be right before the catalog and the heavy
    imports: an unknown method, a missing model file, an unknown model name (without --plugin,
    which may register it; the job checks again after importing it)."""
    if method not in DERIVATIVE_METHODS:
        raise UsageError(f"--method must be one of {', '.join(DERIVATIVE_METHODS)}, not {method!r}")
    if model.lower().endswith(".toml"):
        if not Path(model).is_file():
            raise UsageError(f"--model {model}: no such model file")
    elif not plugin and model not in _known_models():
        raise UsageError(
            f"--model must be one of {', '.join(_known_models())}, a model file FILE.toml "
            f"(docs/models.md) or a model of --plugin; not {model!r}"
        )


class IterationLine:
    """``progress(iteration, cost)`` for the estimator: one line on ``stream`` (stderr),
    rewritten in place with the iteration, the cost and the time so far; only on a terminal
    (``active`` False on a pipe or file, or under --json). ``close()`` clears it."""

    def __init__(self, label: str, stream: Any = None, *, enabled: bool = True) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.label = label
        self.active = enabled and bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.perf_counter()
        self.shown = 0

    def __call__(self, iteration: int, cost: float) -> None:
        if not self.active:
            return
        text = (f"{self.label}: iteration {iteration}, cost {cost:.6g}, "
                f"{time.perf_counter() - self.t0:.1f} s")  # fmt: skip
        self.stream.write("\r" + text.ljust(self.shown))
        self.stream.flush()
        self.shown = len(text)

    def close(self) -> None:
        if self.shown:
            self.stream.write("\r" + " " * self.shown + "\r")
            self.stream.flush()
            self.shown = 0


def _model_fits(cat, maneuvers: str, model: str) -> None:
    """Refuse a built-in model on maneuvers of another axis before the estimators load."""
    from analysis.jobs.derivatives_fit import maneuver_labels, type_mismatch
    from analysis.jobs.lookup import resolve_maneuvers

    msg = type_mismatch(model, maneuver_labels(cat, resolve_maneuvers(cat, maneuvers)))
    if msg:
        raise CliError(msg)


def _controls(start, x0, max_iter, tol, gain, interpolation, noise, force) -> dict:
    """Run-control keywords of the job; values checked before the heavy imports."""
    if interpolation is not None:
        from analysis.estimation.simulation import INTERPOLATIONS

        if interpolation not in INTERPOLATIONS:
            raise UsageError(
                f"--interpolation must be {', '.join(INTERPOLATIONS)}, not {interpolation!r}"
            )
    if max_iter is not None and max_iter < 1:
        raise UsageError(f"--max-iter must be at least 1, not {max_iter}")
    if tol is not None and not tol > 0:
        raise UsageError(f"--tol must be positive, not {tol}")
    return {"start": start, "x0": x0, "max_iter": max_iter, "tol": tol, "gain": gain,
            "interpolation": interpolation, "noise": noise, "force": force}  # fmt: skip


def _moment_biases(text: str | None) -> list[str] | None:
    """'Cl0,Cn0' -> names, 'none' -> [] (shared terms), None -> the job's default."""
    if text is not None and text.strip().lower() == "none":
        return []
    return split_names(text)


def _job_options(
    model, biases, absent, fix, outputs, corrected, no_compat, moment_biases=None
) -> dict:
    from analysis.estimation import available_models
    from analysis.estimation.models import is_model_file

    if not is_model_file(model) and model not in available_models():
        raise UsageError(
            f"--model must be one of {', '.join(available_models())}, a model file FILE.toml "
            f"(docs/models.md) or a model of --plugin; not {model!r}"
        )
    return {
        "bias_free": split_names(biases), "absent": split_names(absent), "fixed": _fixed(fix),
        "outputs": split_names(outputs), "use_compatibility": corrected and not no_compat,
        "moment_biases": _moment_biases(moment_biases),
    }  # fmt: skip


def _plugins(plugin: list[str] | None) -> list[str]:
    from analysis.estimation import EstimationError
    from analysis.jobs.derivatives import import_plugins

    try:
        import_plugins(plugin)
    except EstimationError as exc:
        raise CliError(str(exc)) from exc
    return list(plugin or [])


def _prepare(
    maneuvers: str, method: str, model: str, plugin: list[str] | None, force: bool
) -> tuple[Any, list[str]]:
    """The request checks of both derivatives commands, in order: method and model names,
    the catalog, the model against the maneuvers (unless ``force``), the jobs' methods, the
    plugins (imported); returns (catalog, plugin modules)."""
    _precheck(method, model, plugin)
    cat = open_catalog()
    if not force:
        _model_fits(cat, maneuvers, model)
    from analysis.jobs.derivatives import METHODS

    if method not in METHODS:
        raise UsageError(f"--method must be one of {', '.join(METHODS)}, not {method!r}")
    return cat, _plugins(plugin)


@app.command("derivatives")
def derivatives(
    maneuvers: str = MANEUVERS_OPTION,
    model: str = MODEL_OPTION,
    method: str = typer.Option("oe", "--method", help=METHOD_HELP),
    outputs: str = OUTPUTS_OPTION,
    biases: str = BIASES_OPTION,
    absent: str = ABSENT_OPTION,
    fix: str = FIX_OPTION,
    corrected: bool = CORRECTED_OPTION,
    no_compat: bool = NO_COMPAT_OPTION,
    moment_biases: str = MOMENT_BIASES_OPTION,
    validate: str = typer.Option(
        None,
        "--validate",
        help="Held-out maneuvers (ids or a query) predicted with the estimates; their TIC and "
        "R^2 are stored with the run.",
    ),
    plugin: list[str] = PLUGIN_OPTION,
    start: str = START_OPTION,
    x0: str = X0_OPTION,
    max_iter: int = MAX_ITER_OPTION,
    tol: float = TOL_OPTION,
    gain: str = GAIN_OPTION,
    interpolation: str = INTERPOLATION_OPTION,
    noise: str = NOISE_OPTION,
    force: bool = FORCE_OPTION,
    check: bool = typer.Option(
        False, "--check", help="Only check the request (model, maneuvers, controls); no run."
    ),
    as_json: bool = JSON_OPTION,
) -> None:
    """Stability and control derivatives with standard errors; records a run, its estimates,
    fit quality, modal characteristics (MIL-F-8785C levels) and, in the store, the measured and
    model time histories with residuals."""
    ctl = _controls(start, x0, max_iter, tol, gain, interpolation, noise, force)
    cat, _ = _prepare(maneuvers, method, model, plugin, force)
    from analysis.estimation import EstimationError
    from analysis.jobs.derivatives import check_derivatives, run_derivatives

    opts = _job_options(model, biases, absent, fix, outputs, corrected, no_compat, moment_biases)
    line = IterationLine(f"{model} ({method})", enabled=not as_json and not check)
    extra = {"progress": line} if line.active else {}
    job = run_derivatives if not check else check_derivatives
    try:
        res = job(cat, maneuvers, model=model, method=method, validate=validate,
                  **opts, **ctl, **extra)  # fmt: skip
    except EstimationError as exc:
        raise CliError(str(exc)) from exc
    finally:
        line.close()
    if check:
        if as_json:
            print_json(res)
            return
        typer.echo(f"ok: {model} ({method}) on {', '.join(res['segments'])}; free "
                   f"{', '.join(res['free'])}; start {res['controls']['start']}")  # fmt: skip
        return
    if as_json:
        print_json(res.to_dict())
        return
    rows = [
        {
            "derivative": k,
            "estimate": v,
            "std error": res.std_errors.get(k),
            "rel. sd %": (100 * res.std_errors[k] / abs(v)) if v and k in res.std_errors else None,
            "corrected sd": res.std_errors_corrected.get(k),
        }
        for k, v in res.estimates.items()
    ]
    emit(rows, False, title=f"run {res.run_id}: {model} derivatives ({method}), maneuvers "
                            f"{', '.join(map(str, res.maneuver_ids))}")  # fmt: skip
    typer.echo(
        "std error: Cramer-Rao bound (oe, fem, soe) or coloured-residual (ee, swr); corrected "
        "sd: corrected for coloured residuals; units as stored (per rad for the built-in models)"
    )
    for w in res.warnings:
        typer.echo(f"warning (run status warn): {w}")
    for eq, info in res.stepwise.items():
        stats = f"R^2 {info['r_squared']:.4f}, F {info['f']:.4g}, PSE {info['pse']:.4g}"
        typer.echo(f"stepwise {eq}: entered {', '.join(info['selected'])}; {stats}")
    if res.poorly_identified:
        typer.echo("poorly identified (sd > 50 %): " + ", ".join(res.poorly_identified))
    levels = res.modes.get("levels")
    if levels:
        typer.echo("MIL-F-8785C levels: " + ", ".join(f"{k} {v}" for k, v in levels.items()))
    for name, q in res.validation.items():
        tic = ", ".join(f"{k} {v:.3f}" for k, v in q["tic"].items())
        typer.echo(f"validation {name}: TIC {tic}")


@app.command("batch")
def batch(
    maneuvers: str = MANEUVERS_OPTION,
    model: str = MODEL_OPTION,
    method: str = typer.Option("oe", "--method", help=METHOD_HELP),
    workers: int = typer.Option(
        1, "--workers", "-w", help="Worker processes of a local Dask cluster (1: in process)."
    ),
    scheduler: str = typer.Option(
        None,
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="A running Dask scheduler to send the runs to (default: FTDB_SCHEDULER, else local).",
    ),
    outputs: str = OUTPUTS_OPTION,
    biases: str = BIASES_OPTION,
    absent: str = ABSENT_OPTION,
    fix: str = FIX_OPTION,
    corrected: bool = CORRECTED_OPTION,
    no_compat: bool = NO_COMPAT_OPTION,
    moment_biases: str = MOMENT_BIASES_OPTION,
    plugin: list[str] = PLUGIN_OPTION,
    start: str = START_OPTION,
    x0: str = X0_OPTION,
    max_iter: int = MAX_ITER_OPTION,
    tol: float = TOL_OPTION,
    gain: str = GAIN_OPTION,
    interpolation: str = INTERPOLATION_OPTION,
    noise: str = NOISE_OPTION,
    force: bool = FORCE_OPTION,
    as_json: bool = JSON_OPTION,
) -> None:
    """One derivatives run per maneuver of a query, as tasks on Dask workers (a local cluster
    of --workers processes, or --scheduler); each run is written back as it finishes, a failed
    maneuver is recorded as a failed run with its error."""

    ctl = _controls(start, x0, max_iter, tol, gain, interpolation, noise, force)
    cat, plugins = _prepare(maneuvers, method, model, plugin, force)
    from analysis.estimation import EstimationError
    from analysis.jobs.batch import run_batch

    opts = _job_options(model, biases, absent, fix, outputs, corrected, no_compat, moment_biases)
    kw = dict(model=model, method=method, workers=workers, scheduler=scheduler, plugins=plugins,
              **opts, **ctl)  # fmt: skip
    try:
        if as_json or not sys.stderr.isatty():
            res = run_batch(cat, maneuvers, **kw)
        else:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                       TextColumn("{task.fields[failed]} failed"), TimeElapsedColumn(),
                       TimeRemainingColumn())  # fmt: skip
            # no refresh thread: forked workers start from a single-threaded parent
            with Progress(*columns, console=Console(stderr=True), auto_refresh=False) as bar:
                task = bar.add_task(f"{model} ({method})", total=None, failed=0)
                failed = 0

                def step(done: int, total: int, item) -> None:
                    nonlocal failed
                    failed += item.status == "failed"
                    bar.update(task, completed=done, total=total, failed=failed)
                    bar.refresh()

                res = run_batch(cat, maneuvers, progress=step, **kw)
    except EstimationError as exc:
        raise CliError(str(exc)) from exc
    if as_json:
        print_json(res.to_dict())
        if res.n_failed:
            raise typer.Exit(1)
        return
    emit(
        [{"maneuvers": len(res.items), "done": res.n_done, "of them warn": res.n_warn,
          "failed": res.n_failed,
          "workers": res.workers, "wall s": res.wall_s, "per s": res.throughput}],
        False, title=f"batch: {model} ({method})",
    )  # fmt: skip
    if res.n_done:
        emit(res.estimate_summary(), False, title="estimates over the done runs")
    failed = [{"maneuver": i.maneuver_id, "run": i.run_id, "error": i.error}
              for i in res.items if i.status == "failed"]  # fmt: skip
    if failed:
        emit(failed, False, title="failed maneuvers (stored as failed runs)")
        raise typer.Exit(1)
