"""The pkmctl command line: one small function per subcommand, errors mapped to one stderr line.

Add a subcommand with `@command()`; its body runs under `run_command`, which turns SIGTERM/SIGINT
into `PkmInterrupted` and any `PkmError` into its message and exit code (2 config, 1 user error,
130/143 interrupted), without a traceback:

    @command()
    def simulate(config: ConfigArg, output: OutputOpt = Path("measurement.h5"), quiet: Quiet = False):
        '''Simulate the closed loop on a trajectory.

        Example: pkmctl simulate configs/simulate.yaml -o campaign/measurement.h5
        '''
        settings = load_config(config, SimulateConfig)
        ...
        with atomic_h5(output, "measurement", command_line(), provenance) as out:
            out.dataset("t", t, "s")
"""

import functools
import sys
import time

_STARTED = time.monotonic()  # before the heavy imports below: a command's time includes them
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, TypeVar

import typer

from pkmctl import __version__
from pkmctl.artefacts import KIND_VERSIONS, inspect_artefact, open_artefact, read_provenance
from pkmctl.errors import PkmConfigError, PkmError, PkmInterrupted
from pkmctl.progress import end_line, status_printer
from pkmctl.run_files import command_files
from pkmctl.signals import graceful_signals

T = TypeVar("T")

app = typer.Typer(
    name="pkmctl",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

ConfigArg = Annotated[Path, typer.Argument(help="YAML config of the command.", show_default=False)]
OutputOpt = Annotated[Path, typer.Option("--output", "-o", help="Artefact to write.")]
Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="No progress or diagnostics on stderr.")]
Strict = Annotated[bool, typer.Option("--strict", help="Fail, instead of warning, when an input artefact's own "
                                      "recorded inputs have changed since it was made (stale data).")]


def warner(quiet: bool):
    """Where stage runners send warnings: stderr, unless quiet."""
    return None if quiet else (lambda message: note(message))


def command_line() -> list[str]:
    """The command line of this run for provenance, with the program named `pkmctl` (no local path)."""
    return ["pkmctl", *sys.argv[1:]]


def restart_clock() -> None:
    """Count a command's time from now (a command server's worker: its CLI was imported long before)."""
    global _STARTED
    _STARTED = time.monotonic()


def done(message: str, quiet: bool = False) -> None:
    """The last line of a command: what it made and its headline figure, with the time since the
    command started (imports included), so that a campaign prints one line per stage."""
    note(f"{message} in {time.monotonic() - _STARTED:.1f} s", quiet)


def note(message: str, quiet: bool = False) -> None:
    """A diagnostic line on stderr, unless `quiet`."""
    if not quiet:
        end_line()
        typer.echo(f"pkmctl: {message}", err=True)


def report_error(error: PkmError, output: Path | None = None) -> None:
    """Print `error` on stderr: the located lines of a config error, else one line."""
    end_line()
    if isinstance(error, PkmConfigError):
        lines = error.messages
    elif isinstance(error, PkmInterrupted):
        kept = error.kept or (f"{output} was not written" if output else "nothing was written")
        lines = [f"pkmctl: interrupted by {error.signal_name}; {kept}"]
    else:
        lines = [f"pkmctl: error: {error}"]
    for line in lines:
        typer.echo(line, err=True)


def run_command(func: Callable[[], T], output: Path | None = None) -> T:
    """Run `func` with SIGTERM/SIGINT handled and its files guarded (`run_files`); map a PkmError
    to stderr and exit with its code.

    `output` is the artefact named on the command line; where it is None, the outputs the stage
    declared (from its config) are named in the message of an interruption or a failed write.
    """
    with command_files() as files:
        try:
            with graceful_signals():
                return func()
        except PkmError as error:
            report_error(error, output or _first(files.outputs))
            raise typer.Exit(exit_code(error)) from None
        except OSError as error:  # the disk or the file system, not a bug: say so in one line
            target = output or _first(files.outputs)
            where = f" ({error.filename})" if error.filename else ""
            end_line()
            typer.echo(f"pkmctl: error: {_one_line(error.strerror or str(error))}{where}"
                       + (f"; {target} was not written" if target else ""), err=True)
            raise typer.Exit(1) from None
        except Exception as error:
            # A signal that arrives inside a C extension's callback (h5py visiting links) raises there,
            # and the extension may wrap it (SystemError "returned a result with an exception set"):
            # still an interruption.
            interrupted = _interruption(error)
            if interrupted is None:
                raise
            report_error(interrupted, output or _first(files.outputs))
            raise typer.Exit(exit_code(interrupted)) from None


def exit_code(error: PkmError) -> int:
    """The exit code of an error: 2 for a config or usage error, 128 + the signal for an
    interruption, 1 for any other bad input."""
    if isinstance(error, PkmInterrupted):
        return 128 + error.signum
    return 2 if isinstance(error, PkmConfigError) else 1


def _interruption(error: BaseException) -> PkmInterrupted | None:
    """The PkmInterrupted among the exceptions `error` was raised from or while handling, if any."""
    seen = set()
    while error is not None and id(error) not in seen:
        if isinstance(error, PkmInterrupted):
            return error
        seen.add(id(error))
        error = error.__cause__ or error.__context__
    return None


def _first(paths: list[Path]) -> Path | None:
    return paths[0] if paths else None


def _one_line(text: str) -> str:
    return " ".join(text.split())


def command(name: str | None = None, output_param: str | None = "output") -> Callable[[Callable], Callable]:
    """Register the decorated function as a subcommand run under `run_command`.

    `output_param` names the parameter that holds the output path (None if the command writes none).
    """

    def decorate(func: Callable) -> Callable:
        @functools.wraps(func)
        def wrapper(**kwargs: object) -> object:
            output = kwargs.get(output_param) if output_param else None
            return run_command(lambda: func(**kwargs), output)

        app.command(name)(wrapper)
        return func

    return decorate


def _print_version(value: bool) -> None:
    if value:
        typer.echo(f"pkmctl {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool, typer.Option("--version", callback=_print_version, is_eager=True, help="Print the version.")
    ] = False,
) -> None:
    """Identification and learning control of a hexapod.

    Example: pkmctl inspect campaign/measurement.h5
    """


@command("inspect", output_param=None)
def inspect_command(
    file: Annotated[Path, typer.Argument(help="HDF5 artefact written by pkmctl.", show_default=False)],
    config: Annotated[bool, typer.Option("--config", help="Print only the config the artefact was made with.")] = False,
) -> None:
    """Describe an artefact: kind, schema, datasets with shape and units, provenance and inputs.

    Example: pkmctl inspect campaign/measurement.h5
    """
    if config:
        with open_artefact(file, tuple(KIND_VERSIONS)) as artefact:
            typer.echo(read_provenance(artefact).config_yaml, nl=False)
    else:
        typer.echo(inspect_artefact(file), nl=False)


@command("design-trajectory")
def design_trajectory_command(
    config: ConfigArg,
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Trajectory artefact to write.")] = None,
    quiet: Quiet = False,
) -> None:
    """Sample a task (circle, square) or Fourier trajectory at the controller rate, or optimise an
    excitation (kind: excitation) for the condition number of the base regressor; check it against
    every limit of the machine, and write the trajectory artefact.

    Example: pkmctl design-trajectory configs/campaign/circle.yaml -o campaign/circle.h5
    """
    from pkmctl.commands import design_trajectory
    target, design = design_trajectory.run(config, output, command_line(), status_printer(quiet))
    record = design.trajectory
    headline = f"trajectory of {record.time[-1] - record.time[0]:.2f} s ({len(record.time)} samples)"
    if design.optimisation is not None:
        headline += f", base-regressor condition number {design.optimisation.condition_number:.2f}"
    done(f"{headline}; wrote {target}", quiet)


@command("simulate")
def simulate_command(
    config: ConfigArg,
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Measurement artefact to write.")] = None,
    trajectory: Annotated[Path | None, typer.Option("--trajectory", "-t", help="Trajectory artefact to run.")] = None,
    quiet: Quiet = False,
    strict: Strict = False,
) -> None:
    """Simulate the closed loop of the embedded hexapod on a trajectory: sampled PD or computed-force
    feedback, optional feedforward and reference correction, sensors with noise; writes what the
    machine measures apart from the simulation's ground truth.

    Example: pkmctl simulate configs/campaign/simulate_circle_pd.yaml -o campaign/circle_pd.h5
    """
    from pkmctl.commands import simulate

    target, saturated = simulate.run(config, output, trajectory, command_line(), quiet, strict=strict,
                                     warn=warner(quiet))
    if saturated.any():
        note(f"force command saturated on {int(saturated.sum())} strut-samples "
             f"(per strut: {saturated.astype(int).tolist()})", quiet)
    done(f"wrote {target}", quiet)


@command("identify")
def identify_command(
    config: ConfigArg,
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Parameter artefact to write.")] = None,
    quiet: Quiet = False,
    strict: Strict = False,
) -> None:
    """Identify the base parameters of the rigid-body and friction model by least squares from
    measurement artefacts, with their uncertainty, and validate them on other measurements. Writes
    the parameter artefact and, beside it, <stem>.csv and <stem>_validation.csv.

    Example: pkmctl identify configs/campaign/identify.yaml -o campaign/parameters.h5
    """
    from pkmctl.commands import identify

    target, result = identify.run(config, output, command_line(), strict=strict, warn=warner(quiet))
    done(f"{result.base.count} base parameters ({result.base.structure.describe()}); condition number "
         f"{result.estimate.condition_number:.1f}; wrote {target}", quiet)


@command("blocked-piston-test")
def blocked_piston_test_command(
    config: ConfigArg,
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Measurement artefact to write.")] = None,
    quiet: Quiet = False,
) -> None:
    """Run the blocked-piston leakage test on a hydraulic machine's truth plant (every piston
    clamped, every valve stepped through small openings) and write it as a measurement artefact for
    identify-actuators.

    Example: pkmctl blocked-piston-test configs/hsp/blocked_piston.yaml -o hsp_blocked.h5
    """
    from pkmctl.commands import blocked_piston_test

    target, record = blocked_piston_test.run(config, output, command_line())
    done(f"{len(record.time)} samples of the pistons blocked; wrote {target}", quiet)


@command("identify-actuators")
def identify_actuators_command(
    config: ConfigArg,
    output: Annotated[Path | None, typer.Option("--output", "-o", help="CSV table to write.")] = None,
    quiet: Quiet = False,
    strict: Strict = False,
) -> None:
    """Identify each hydraulic cylinder's flow gain, bulk modulus, valve frequency and leakage from
    the chamber-pressure equations (docs/hsp.md, Actuator identification), with their uncertainty,
    from measurement artefacts of normal motion and of blocked-piston tests. Writes a CSV table,
    one row per cylinder.

    Example: pkmctl identify-actuators configs/hsp/identify_actuators.yaml -o hsp_actuators.csv
    """
    from pkmctl.commands import identify_actuators

    target, result = identify_actuators.run(config, output, strict=strict, warn=warner(quiet))
    done(f"6 cylinders; flow gain {result.flow_gain.mean():.4g} m^3/(s sqrt(Pa)), bulk modulus "
         f"{result.bulk_modulus.mean():.4g} Pa (means); wrote {target}", quiet)


@command("feedforward")
def feedforward_command(
    config: ConfigArg,
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Feedforward artefact to write.")] = None,
    quiet: Quiet = False,
    strict: Strict = False,
) -> None:
    """Compute the strut forces that the identified model predicts along a trajectory (rigid body
    only, rigid body and friction, or the nominal CAD parameters), for `simulate` to feed forward.

    Example: pkmctl feedforward my_feedforward.yaml -o campaign/validation_circle_ff.h5
    """
    from pkmctl.commands import feedforward

    done(f"wrote {feedforward.run(config, output, command_line(), strict=strict, warn=warner(quiet))}", quiet)


@command("evaluate-feedforward")
def evaluate_feedforward_command(
    config: ConfigArg,
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Tracking artefact to write.")] = None,
    quiet: Quiet = False,
    strict: Strict = False,
) -> None:
    """Simulate one trajectory with PD only and with each feedforward variant, and write the
    tracking errors per strut and of the Cartesian path (<stem>.csv beside the artefact).

    Example: pkmctl evaluate-feedforward configs/campaign/evaluate_feedforward.yaml -o campaign/tracking.h5
    """
    from pkmctl.commands import evaluate_feedforward

    target, table = evaluate_feedforward.run(config, output, command_line(), quiet, strict=strict,
                                             warn=warner(quiet))
    path = table[table.strut == "path"].set_index("variant")["rms_true_m"]
    done("RMS path error: " + ", ".join(f"{v} {1e6 * e:.0f} um" for v, e in path.items()) + f"; wrote {target}", quiet)


@command("evaluate-actuator-feedforward")
def evaluate_actuator_feedforward_command(
    config: ConfigArg,
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Tracking artefact to write.")] = None,
    quiet: Quiet = False,
    strict: Strict = False,
) -> None:
    """Simulate one trajectory on a hydraulic machine with each controller variant (no feedforward,
    velocity, the preset's own, the identified actuator model, it and the identified mechanism) and
    write the tracking errors per strut and of the Cartesian path (<stem>.csv beside the artefact).

    Example: pkmctl evaluate-actuator-feedforward configs/campaign/tracking_heave.yaml
    """
    from pkmctl.commands import evaluate_actuator_feedforward

    target, table = evaluate_actuator_feedforward.run(config, output, command_line(), quiet, strict=strict,
                                                      warn=warner(quiet))
    struts = table[table.strut != "path"].groupby("variant", sort=False)["rms_true_m"]
    done("RMS strut error: " + ", ".join(f"{v} {1e6 * float((e ** 2).mean() ** 0.5):.0f} um" for v, e in struts)
         + f"; wrote {target}", quiet)


@command("ilc-run")
def ilc_run_command(
    config: ConfigArg,
    output: Annotated[Path | None, typer.Option("--output", "-o", help="ILC artefact to write.")] = None,
    quiet: Quiet = False,
    strict: Strict = False,
) -> None:
    """Iterative learning control on the simulated hexapod: measure the closed loop's 6 x 6 response,
    tune phase-lead or contraction-mapping learning, refuse a design that fails the coupled
    convergence gate, run the trials, and write every trial (<stem>.csv: e_RMS per trial and strut).

    Example: pkmctl ilc-run configs/campaign/ilc_circle_pl.yaml -o campaign/ilc_circle_pl.h5
    """
    from pkmctl.commands import ilc_run
    target, result = ilc_run.run(config, output, command_line(), strict=strict, warn=warner(quiet),
                                 progress=status_printer(quiet))
    from pkmctl.control.laws.base import factor_text

    design, trials = result.design, result.trials
    if trials.stopped:  # a safety trip ended the iteration (docs/safety.md)
        note(trials.stopped, quiet)
    done(f"{design.kind}: coupled convergence factor {factor_text(design.factor)} at {design.factor_freq_hz:.1f} Hz; "
         f"e_RMS {1e6 * trials.e_rms_true[0].max():.1f} -> {1e6 * trials.e_rms_true[-1].max():.1f} um "
         f"(noise floor {1e6 * trials.noise_floor.max():.1f} um); "
         f"wrote {target}", quiet)


@command("ilc-design")
def ilc_design_command(
    config: ConfigArg,
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Design artefact to write.")] = None,
    quiet: Quiet = False,
) -> None:
    """Tune a learning law on a measured response artefact for the trials of a trajectory, refuse a
    response of too little coherence and a design that fails the coupled convergence gate, and write
    the learning design (docs/real-machine.md).

    Example: pkmctl ilc-design ilc_design.yaml -o campaign/design.h5
    """
    from pkmctl.commands import ilc_design
    from pkmctl.control.laws.base import factor_text

    target, design = ilc_design.run(config, output, command_line())
    done(f"{design.law.describe()}; coupled convergence factor {factor_text(design.factor)} at "
         f"{design.factor_freq_hz:.1f} Hz; wrote {target}", quiet)


@command("ilc-step")
def ilc_step_command(
    config: ConfigArg,
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Next correction artefact to write.")] = None,
    measurement: Annotated[Path | None, typer.Option("--measurement", "-m", help="Imported measurement of this trial.")] = None,
    correction: Annotated[Path | None, typer.Option("--correction", help="Correction this trial ran with.")] = None,
    history: Annotated[Path | None, typer.Option("--history", help="Trial history of the previous step.")] = None,
    quiet: Quiet = False,
) -> None:
    """One trial of learning control on a machine reached through files: align the trial's imported
    measurement, update the correction by the design's law, check it against the stroke, speed and
    force limits, and write the next correction, its controller CSV (<stem>.csv) and the trial history
    (<stem>_history.h5) (docs/real-machine.md).

    Example: pkmctl ilc-step ilc_step.yaml -m trial3.h5 --correction c3.h5 --history c3_history.h5 -o c4.h5
    """
    from pkmctl.commands import ilc_step

    target, result = ilc_step.run(config, output, command_line(), measurement=measurement, correction=correction,
                                  history=history)
    for message in result.messages:
        note(message, quiet)
    rms = result.history.e_rms
    done(f"trial {len(rms) - 1}: e_RMS {1e6 * rms[-1].max():.2f} um (trial 0 {1e6 * rms[0].max():.2f} um); "
         f"wrote {target}", quiet)


@command("response-excitation")
def response_excitation_command(
    config: ConfigArg,
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Excitation artefact to write.")] = None,
    quiet: Quiet = False,
) -> None:
    """Write the multisine runs that measure the 6 x 6 response on a real machine: the excitation
    artefact and one controller CSV per run (<stem>_run0.csv without excitation, <stem>_run<i>.csv
    exciting strut i).

    Example: pkmctl response-excitation response_excitation.yaml -o campaign/excitation_runs.h5
    """
    from pkmctl.commands import response_excitation

    target, runs = response_excitation.run(config, output, command_line())
    done(f"7 runs of {runs.periods} periods of {runs.n_period} samples; wrote {target}", quiet)


@command("response-build")
def response_build_command(
    config: ConfigArg,
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Response artefact to write.")] = None,
    quiet: Quiet = False,
) -> None:
    """Build the 6 x 6 response with its coherence from the imported measurements of the runs of a
    response-excitation artefact.

    Example: pkmctl response-build response_build.yaml -o campaign/response.h5
    """
    from pkmctl.commands import response_build

    target, response = response_build.run(config, output, command_line())
    k = response.response.shape[1]
    done(f"{len(response.freqs)} frequencies up to {response.freqs.max():.0f} Hz; diagonal coherence from "
         f"{response.coherence[:, range(k), range(k)].min():.3f}; wrote {target}", quiet)


@command("response-import")
def response_import_command(
    config: ConfigArg,
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Response artefact to write.")] = None,
    csv: Annotated[Path | None, typer.Option("--csv", help="Response CSV (instead of the config's csv).")] = None,
    quiet: Quiet = False,
) -> None:
    """Import a 6 x 6 response measured elsewhere from CSV (frequency_Hz; real and imaginary part and
    coherence of every entry; docs/controller-csv.md) as a response artefact.

    Example: pkmctl response-import response_import.yaml --csv analyser.csv -o campaign/response.h5
    """
    from pkmctl.commands import response_import

    target, response = response_import.run(config, output, csv, command_line())
    done(f"{len(response.freqs)} frequencies up to {response.freqs.max():.0f} Hz; wrote {target}", quiet)


@command("sweep")
def sweep_command(
    config: ConfigArg,
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Folder of the sweep (instead of the config's output).")] = None,
    scheduler: Annotated[str | None, typer.Option("--scheduler", help="Address of a running Dask scheduler "
                                                  "(default: the config's, DASK_SCHEDULER_ADDRESS, else a local cluster).")] = None,
    workers: Annotated[int | None, typer.Option("--workers", min=1, help="Workers of the local cluster (default: the config's, else one per core).")] = None,
    quiet: Quiet = False,
) -> None:
    """Run a chain of stages for every point of a grid, zipped lists or seeds, on Dask; each point's
    artefacts in <output>/points/ are named by the hash of their config and inputs (a rerun skips
    the points done), failed points are recorded with their message, and <output>/table.csv and
    table.h5 hold the figures the sweep names, point by point.

    Example: pkmctl sweep configs/sweeps/learning_gain_noise.yaml
    """
    import os

    from pkmctl.sweep_workers import start_fork_server

    if scheduler is None and not os.environ.get("DASK_SCHEDULER_ADDRESS"):
        start_fork_server()  # a local cluster's workers are likely: their imports overlap this process's
    from pkmctl.commands import sweep

    show = status_printer(quiet)
    progress = None if show is None else (lambda p: show(_sweep_status(p)))
    result = sweep.run(config, output, command_line(), scheduler=scheduler, workers=workers, progress=progress)
    failed = result.failed
    if failed:
        note(f"{len(failed)} of {len(result.outcomes)} points failed (status and message in the table); "
             f"first: point {failed[0].index}: {failed[0].message}", quiet)
    done(f"{len(result.outcomes) - len(failed)} points done; wrote {result.plan.folder / 'table.csv'}", quiet)


def _sweep_status(p) -> str:
    left = "" if p.seconds_left is None else f", {p.seconds_left / 60:.1f} min left"
    return f"sweep: {p.done}/{p.total} done, {p.running} running, {p.failed} failed{left}"


@command("report")
def report_command(
    config: ConfigArg,
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Folder to write the report into.")] = None,
    quiet: Quiet = False,
    strict: Strict = False,
) -> None:
    """Write a campaign's report: report.html (self-contained, opening with the paper's claims and
    their verdicts on this campaign), report.pdf (the same as one document), its figures as PNG and
    PDF, its tables as CSV, and figure_data.h5 (the data behind every figure), all into one folder.

    Example: pkmctl report configs/campaign/report.yaml -o campaign/report
    """
    from pkmctl.commands import report

    page, figures, tables = report.run(config, output, command_line(), strict=strict, warn=warner(quiet))
    done(f"{len(figures)} figures, {len(tables)} tables; wrote {page}", quiet)


@command("init", output_param=None)
def init_command(
    folder: Annotated[Path, typer.Argument(help="New campaign folder (must not exist, or be empty).", show_default=False)],
    machine: Annotated[Path | None, typer.Option("--machine", help=(
        "Your machine preset (a YAML file) instead of the default one, or a bundled machine's name (hsp: the "
        "hydraulic hexapod's own campaign)."))] = None,
    quiet: Quiet = False,
) -> None:
    """Create a campaign folder: the default configs (machine preset, campaign, studies, schemas),
    a Makefile whose `make campaign` runs the whole chain to the report, and a README.
    `--machine hsp` makes the HSP campaign (docs/hsp.md, The HSP campaign).

    Example: pkmctl init my_campaign --machine my_hexapod.yaml
    """
    from pkmctl.commands import init

    files = init.run(folder, machine)
    note(f"wrote {len(files)} files into {folder}; run `make campaign` there", quiet)


@app.command("serve", context_settings={"allow_extra_args": True, "ignore_unknown_options": True})
def serve_command(
    command_and_arguments: Annotated[list[str], typer.Argument(
        help="The command to run (a make, a script), with its arguments.", show_default=False, metavar="COMMAND...")],
) -> None:
    """Run COMMAND with a warm command server: every pkmctl command it starts forks from one process
    that has imported pkmctl and loaded its compiled kernels, instead of paying 1-2 s of start each
    (docs/architecture.md, The command server). Exits with COMMAND's status. `make campaign` uses it.

    Example: pkmctl serve -- make -C my_campaign campaign
    """
    from pkmctl.command_server import around

    try:
        status = around(command_and_arguments)
    except OSError as error:
        raise typer.BadParameter(f"cannot run {command_and_arguments[0]!r}: {error.strerror}") from None
    raise typer.Exit(status if status >= 0 else 128 - status)


@command("diff", output_param=None)
def diff_command(
    a: Annotated[Path, typer.Argument(help="First artefact.", show_default=False)],
    b: Annotated[Path, typer.Argument(help="Second artefact.", show_default=False)],
    rtol: Annotated[float, typer.Option("--rtol", help="Relative tolerance of values (finite, >= 0).")] = 1e-9,
    atol: Annotated[float, typer.Option("--atol", help="Absolute tolerance of values (finite, >= 0).")] = 0.0,
    tolerances: Annotated[Path | None, typer.Option(
        "--tolerances", help="YAML file of tolerances per quantity (units or path); replaces --rtol/--atol.")] = None,
    provenance: Annotated[bool, typer.Option("--provenance", help="Compare provenance and command lines too.")] = False,
) -> None:
    """Compare two artefacts by content: structure, shapes, units, values and attributes within
    tolerances (provenance ignored unless asked); a NaN or Inf never matches. Exit 0 when they
    match, 1 when they differ, 2 for bad tolerances.

    Example: pkmctl diff data/golden/campaign/circle.h5 campaign/circle.h5 --tolerances data/golden/tolerances.yaml
    """
    from pkmctl.compare import MAX_LISTED, Tolerances, diff_artefacts

    limits = Tolerances.from_file(tolerances) if tolerances is not None else Tolerances(rtol, atol)
    lines = diff_artefacts(a, b, limits, provenance)
    for line in lines[:MAX_LISTED]:
        typer.echo(line)
    if len(lines) > MAX_LISTED:
        typer.echo(f"... and {len(lines) - MAX_LISTED} more differences")
    if lines:
        raise typer.Exit(1)


@command("schema", output_param=None)
def schema_command(
    folder: Annotated[Path, typer.Argument(help="Folder for the <config>.schema.json files.")] = Path("configs/schema"),
) -> None:
    """Write the JSON Schema of every config (the machine preset and each stage's config).

    Example: pkmctl schema configs/schema
    """
    from pkmctl.config import STAGE_CONFIGS
    from pkmctl.artefacts import write_json_schemas

    for path in write_json_schemas(STAGE_CONFIGS, folder):
        typer.echo(str(path))


@command("import-measurements")
def import_measurements_command(
    config: ConfigArg,
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Measurement artefact to write.")] = None,
    csv: Annotated[Path | None, typer.Option("--csv", help="Measurement CSV (instead of the config's csv).")] = None,
    quiet: Quiet = False,
) -> None:
    """Import measurements logged on a real machine from a CSV (layout: docs/measurement-csv.md) as
    a measurement artefact, the same as simulate writes apart from the simulation's ground truth.

    Example: pkmctl import-measurements configs/campaign/import_run1.yaml -o campaign/run1.h5
    """
    from pkmctl.commands import import_measurements

    target = import_measurements.run(config, output, csv, command_line(), warn=warner(quiet))
    done(f"wrote {target}", quiet)


def main() -> None:
    """Run the command line (the console script is `pkmctl.entry:main`). Usage errors are one line
    on stderr with exit 2, like config errors."""
    from typer._click import exceptions as click  # typer's own copy of click (pinned typer version)

    try:
        code = typer.main.get_command(app).main(prog_name="pkmctl", standalone_mode=False)
    except PkmError as error:  # raised outside a command body, e.g. in an option callback
        report_error(error)
        sys.exit(exit_code(error))
    except click.UsageError as error:
        where = f" (see pkmctl {error.ctx.command_path.removeprefix('pkmctl').strip()} --help)".replace("  ", " ") \
            if error.ctx is not None else ""
        typer.echo(f"pkmctl: usage: {_one_line(error.format_message())}{where}", err=True)
        sys.exit(2)
    except click.ClickException as error:
        typer.echo(f"pkmctl: error: {_one_line(error.format_message())}", err=True)
        sys.exit(error.exit_code)
    except typer.Abort:
        typer.echo("pkmctl: interrupted; nothing was written", err=True)
        sys.exit(130)
    sys.exit(code if isinstance(code, int) else 0)
