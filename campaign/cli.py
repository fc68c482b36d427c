"""The ``mcloads`` command line.

Subcommands::

    mcloads model list
    mcloads model show NAME [--axis lateral|longitudinal] [--condition pad|free] [--modes N]
    mcloads example list
    mcloads example write NAME PATH
    mcloads validate [CONFIG]
    mcloads run [CONFIG] [--out DIR] [--cases N] [--batch-size N] [--smoke] [--workers N]
                [--scheduler ADDRESS] [--resume] [--force] [--quiet | --progress MODE]
    mcloads status DIR
    mcloads stats DIR [--quiet | --progress MODE]
    mcloads report DIR [--html] [--pdf] [--quiet | --progress MODE]

User mistakes (bad files, unknown names) print one clear message and exit with status 2,
never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mcloads.models.errors import InputError
from mcloads.models.modes import mode_table

from . import __version__
from .store import FILES

EXIT_USER_ERROR = 2
EXIT_CASE_FAILURES = 3
SMOKE_CASES = 16


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mcloads",
        description="Monte Carlo statistical loads campaigns for launch vehicles.",
    )
    parser.add_argument("--version", action="version", version=f"mcloads {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    model = sub.add_parser("model", help="list, inspect and check vehicles (library names "
                                         "or vehicle.toml files)")
    msub = model.add_subparsers(dest="model_command", metavar="ACTION")
    msub.add_parser("list", help="list the vehicles in the library")
    show = msub.add_parser("show", help="print a vehicle's roles and mode table")
    show.add_argument("name", help="library vehicle name (atlas-centaur-surveyor) or the path "
                                   "of a vehicle.toml or of its folder")
    show.add_argument("--axis", choices=("lateral", "longitudinal"), default="lateral")
    show.add_argument("--condition", default="pad",
                      help="pad: on the launcher (fixed); free: launcher removed; or one of "
                           "the vehicle's own conditions (flight: free-free at the flight "
                           "mass state, lateral)")
    show.add_argument("--modes", type=int, default=15, metavar="N",
                      help="number of modes to print (default 15)")
    check = msub.add_parser("check", help="check a vehicle file: every problem in one pass "
                                          "(exit 2 on any)")
    check.add_argument("name", help="path of a vehicle.toml or of its folder (or a library "
                                    "name)")

    example = sub.add_parser("example", help="list or write the shipped example campaigns")
    esub = example.add_subparsers(dest="example_command", metavar="ACTION")
    esub.add_parser("list", help="list the shipped example campaigns")
    write = esub.add_parser("write", help="write an example campaign file (or an example "
                                          "folder, e.g. vehicle-beam, into a folder)")
    write.add_argument("name")
    write.add_argument("path", type=Path)
    write.add_argument("--force", action="store_true", help="overwrite existing files")

    validate = sub.add_parser("validate", help="check a campaign file without running a case")
    validate.add_argument("config", nargs="?", type=Path,
                          help="campaign TOML (default: the embedded liftoff campaign)")
    validate.add_argument("--truncation-check", action="store_true",
                          help="also run the mode-set truncation check: cases 0-2 with the "
                               "kept modes and with every mode (a few seconds)")

    run = sub.add_parser("run", help="run (or resume) a campaign",
                         description="Run a campaign; on an existing output directory, resume it.")
    run.add_argument("config", nargs="?", type=Path,
                     help="campaign TOML (default: the embedded liftoff campaign)")
    run.add_argument("--out", type=Path, metavar="DIR",
                     help="output directory (default ./mcloads-campaigns/<campaign name>)")
    run.add_argument("--cases", type=int, metavar="N", help="number of cases (overrides the file)")
    run.add_argument("--batch-size", type=int, metavar="N", help="cases per batched task")
    run.add_argument("--smoke", action="store_true",
                     help=f"a small campaign ({SMOKE_CASES} cases unless --cases) through the "
                          "whole pipeline, flagged as a smoke run in every output")
    run.add_argument("--workers", type=int, default=None, metavar="N",
                     help="local worker processes (default: the number of cores; 0: run "
                          "synchronously in this process)")
    run.add_argument("--scheduler", metavar="ADDRESS",
                     help="attach to an existing Dask scheduler, e.g. tcp://host:8786")
    run.add_argument("--resume", action="store_true",
                     help="resume an existing directory (the default when it exists)")
    run.add_argument("--force", action="store_true",
                     help="start over in an existing directory: its previous campaign is "
                          "moved aside into DIR/.superseded-<time>/ before any case runs")
    run.add_argument("--no-report", action="store_true", help="skip statistics and report")
    _add_progress_args(run)

    status = sub.add_parser("status", help="report on a running or finished campaign")
    status.add_argument("dir", type=Path)

    stats = sub.add_parser("stats", help="compute the campaign statistics of DIR")
    stats.add_argument("dir", type=Path)
    _add_progress_args(stats)

    rerun = sub.add_parser("rerun", help="rebuild one case with full time histories")
    rerun.add_argument("dir", type=Path)
    rerun.add_argument("case_id", type=int)

    report = sub.add_parser("report", help="write report.html / report.pdf for DIR")
    report.add_argument("dir", type=Path)
    report.add_argument("--html", action="store_true", help="HTML only (default: both)")
    report.add_argument("--pdf", action="store_true", help="PDF only (default: both)")
    _add_progress_args(report)
    return parser


def _add_progress_args(cmd: argparse.ArgumentParser) -> None:
    """``--quiet`` / ``--progress MODE`` of the commands that show their phases."""
    group = cmd.add_mutually_exclusive_group()
    group.add_argument("--quiet", action="store_true",
                       help="no progress display and no timing summary (errors and the "
                            "results stay)")
    group.add_argument("--progress", choices=("auto", "tty", "lines", "json"), default="auto",
                       help="progress on stderr: auto (an updating line on a terminal, "
                            "periodic lines otherwise; the default), tty, lines, or json "
                            "(one JSON object per update, for CI logs)")


def _reporter(args, stream=None):
    """The :class:`~mcloads.campaign.progress.PhaseReporter` the flags ask for."""
    from .progress import PhaseReporter

    mode = "quiet" if getattr(args, "quiet", False) else getattr(args, "progress", "auto")
    return PhaseReporter(stream=stream, mode=mode)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``mcloads`` console script."""
    parser = _build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    handler = {
        "model": _cmd_model,
        "example": _cmd_example,
        "validate": _cmd_validate,
        "run": _cmd_run,
        "status": _cmd_status,
        "stats": _cmd_stats,
        "rerun": _cmd_rerun,
        "report": _cmd_report,
    }[args.command]
    try:
        return handler(args, parser) or 0
    except InputError as err:
        print(f"mcloads: error: {err}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print("mcloads: interrupted", file=sys.stderr)
        return 130


def _vehicle_arg(name: str) -> str:
    """A library name as given; a path made absolute (a folder: its vehicle.toml)."""
    from mcloads.models.library import is_vehicle_path, list_vehicles, vehicle_file

    if name in list_vehicles():
        return name
    path = vehicle_file(name)
    if not is_vehicle_path(name) and not path.exists():
        raise InputError("vehicle", "a library vehicle (one of " + ", ".join(
            map(repr, list_vehicles())) + ") or the path of a vehicle.toml", name)
    if not path.is_file():
        raise InputError(str(path), "an existing vehicle.toml", None, detail="file not found")
    return str(path)


def _cmd_model(args, parser) -> int:
    from mcloads.models.library import get_vehicle, list_vehicles, load_vehicle

    if args.model_command == "list":
        for name in list_vehicles():
            print(name)
        return 0
    if args.model_command == "check":
        from mcloads.models.vehicle import check_vehicle

        vehicle = _vehicle_arg(args.name)
        if vehicle in list_vehicles():
            vehicle = str(get_vehicle(vehicle).path)
        problems = check_vehicle(vehicle)
        for line in problems:
            print(f"mcloads: error: {line}", file=sys.stderr)
        if problems:
            print(f"mcloads: {len(problems)} problem{'s' if len(problems) > 1 else ''} in "
                  f"{vehicle}", file=sys.stderr)
            return EXIT_USER_ERROR
        print(format_vehicle_summary(get_vehicle(vehicle)))
        print(f"{vehicle}: OK")
        return 0
    if args.model_command != "show":
        parser.parse_args(["model", "--help"])
        return 0
    if args.modes < 1:
        raise InputError("--modes", "an integer >= 1", args.modes)
    vehicle = _vehicle_arg(args.name)
    info = get_vehicle(vehicle).info
    if args.axis not in info.axes or args.condition not in info.conditions:
        raise InputError("--axis/--condition", f"an axis of {list(info.axes)} and a condition "
                         f"of {list(info.conditions)} (vehicle {info.name!r})",
                         f"{args.axis} {args.condition}")
    model = load_vehicle(vehicle, axis=args.axis, condition=args.condition)
    if vehicle not in list_vehicles():
        print(format_vehicle_summary(get_vehicle(vehicle)))
        print()
    print(format_mode_table(model, args.modes))
    return 0


def format_vehicle_summary(vehicle) -> str:
    """Text summary of a vehicle's roles: units, models, launcher, engines, interfaces."""
    info = vehicle.info
    lines = [f"vehicle {info.name!r} ({info.source}): {info.description}",
             f"  units {info.units}; axes {', '.join(info.axes)}; conditions "
             f"{', '.join(info.conditions)}",
             ("  no launcher role" if info.launcher is None else
              f"  launcher node {info.launcher_node} on ground node {info.ground_node}"
              + ("" if info.launcher.contact_stiffness is None
                 else f", contact stiffness {info.launcher.contact_stiffness:g}"))]
    for e in info.engines.values():
        lines.append(f"  engine role {e.name!r}: node {e.node}, gimbal {e.gimbal}, moment node "
                     f"{e.moment_node}, arm {e.arm:g}"
                     + ("" if e.thrust is None else f", thrust {e.thrust:g}"))
    for name, itf in info.interfaces.items():
        lines.append(f"  interface {name!r} ({itf.label}): node {itf.node}, element "
                     f"{itf.element_aft}, station {itf.station_in:g}, radius {itf.radius_in:g}")
    if info.payload_nodes:
        lines.append(f"  payload nodes {', '.join(info.payload_nodes)}")
    if info.node_groups:
        lines.append(f"  node groups {', '.join(info.node_groups)}")
    return "\n".join(lines)


def format_mode_table(model, n_modes: int) -> str:
    """Text mode table: mode, frequency [Hz], generalized mass, description."""
    table = mode_table(model).head(n_modes)
    from mcloads.models.units import get_system

    mass_unit = get_system(model.units).label("mass")
    lines = [
        f"{model.name}  (units {model.units})",
        "generalized mass: mode shapes scaled to unit maximum "
        + ("lateral" if model.axis == "lateral" else "axial") + " displacement",
        "",
        f"{'mode':>4}  {'frequency [Hz]':>14}  {'gen. mass [' + mass_unit + ']':>24}  description",
    ]
    for row in table.itertuples(index=False):
        freq = "0 (rigid)" if row.rigid else f"{row.frequency_hz:.4g}"
        lines.append(f"{row.mode:>4}  {freq:>14}  {row.generalized_mass:>24.5g}  {row.description}")
    return "\n".join(lines)


def _write_example_folder(name: str, path: Path, force: bool) -> int:
    """Write the example folder ``name`` (a vehicle and its campaigns) into ``path``."""
    from .config import example_folder_files

    files = example_folder_files(name)
    if path.exists() and not path.is_dir():
        raise InputError(str(path), "a folder to write the example into", None,
                         detail="a file")
    if not path.parent.is_dir():
        raise InputError(str(path), "a path in an existing folder", None,
                         detail=f"no folder {path.parent}")
    clash = [rel for rel in files if (path / rel).exists()]
    if clash and not force:
        raise InputError(str(path / clash[0]), "a path that does not exist yet (or --force)",
                         None, detail="file exists")
    try:
        for rel, data in files.items():
            (path / rel).parent.mkdir(parents=True, exist_ok=True)
            (path / rel).write_bytes(data)
    except OSError as exc:
        raise InputError(str(path), "a writable folder", None,
                         detail=exc.strerror or str(exc)) from None
    print(f"wrote {len(files)} files into {path}")
    return 0


def _cmd_example(args, parser) -> int:
    from .config import example_folders, example_names, example_text

    if args.example_command == "list":
        for name in example_names():
            print(name)
        return 0
    if args.example_command != "write":
        parser.parse_args(["example", "--help"])
        return 0
    if args.name in example_folders():
        return _write_example_folder(args.name, args.path, args.force)
    text = example_text(args.name)
    path = args.path
    if path.is_dir():
        raise InputError(str(path), "a file path to write the example to (e.g. "
                         f"{path / (args.name + '.toml')})", None, detail="a directory")
    if not path.parent.is_dir():
        raise InputError(str(path), "a path in an existing folder", None,
                         detail=f"no folder {path.parent}")
    if path.exists() and not args.force:
        raise InputError(str(path), "a path that does not exist yet (or --force)", None,
                         detail="file exists")
    try:
        path.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise InputError(str(path), "a writable file path", None,
                         detail=exc.strerror or str(exc)) from None
    print(f"wrote {path}")
    return 0


def _cmd_validate(args, parser) -> int:
    from .config import load_config

    cfg = load_config(args.config)
    print(f"{cfg.source}: OK  (campaign {cfg.name!r}, {cfg.cases} cases, units {cfg.units}, "
          f"config hash {cfg.config_hash[:12]})")
    for axis, rule in cfg.model.mode_rule:
        print(f"  {axis} modes: {rule}")
    if args.truncation_check:
        from .runner import build_campaign_context
        from .truncation import summary_line, truncation_table

        print(summary_line(truncation_table(cfg, build_campaign_context(cfg)), cfg))
    return 0


def _cmd_run(args, parser) -> int:
    reporter = _reporter(args)  # its clock starts now: "total" is the whole command
    if reporter.mode == "tty":  # at once (an error erases it); piped: once the campaign is
        reporter.phase("models")  # valid and its directory locked (an error: one line)
    try:
        return _run_command(args, reporter)
    except BaseException:
        reporter.clear()  # the error message on a line of its own
        raise


def _run_command(args, reporter) -> int:
    import os

    from .config import load_config
    from .runner import run_campaign

    if args.scheduler is not None:  # its form before any work; that it answers: run_campaign
        from .dispatch import check_scheduler_address

        check_scheduler_address(args.scheduler)
    cases = args.cases
    if args.smoke and cases is None:
        cases = SMOKE_CASES
    cfg = load_config(args.config, overrides={"cases": cases, "batch_size": args.batch_size})
    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    if workers < 0:
        raise InputError("--workers", "an integer >= 0", workers)
    summary = run_campaign(cfg, args.out, workers=workers, scheduler=args.scheduler,
                           resume=True, force=args.force, smoke=args.smoke, reporter=reporter)
    reporter.end()
    for line in summary.lines():
        if reporter.mode == "quiet" and line.startswith("mcloads: time in batches"):
            continue  # --quiet: no timing lines
        print(line)
    if not args.no_report:
        _post_run(summary.out_dir, reporter)
    reporter.summary()
    if summary.failed and cfg.run.fail_on_case_errors:
        return EXIT_CASE_FAILURES
    return 0


def _post_run(out_dir: Path, reporter=None) -> None:
    """Statistics and the report at the end of a run."""
    if not _case_counts(out_dir)[0]:
        print("mcloads: no case completed: no statistics and no report", file=sys.stderr)
        return
    _stats(out_dir, reporter)
    _report(out_dir, html=True, pdf=True, reporter=reporter)


def _stats(out_dir: Path, reporter=None) -> None:
    from .progress import NullReporter
    from .statistics.campaign_stats import compute_campaign_statistics, summary_lines

    reporter = reporter if reporter is not None else NullReporter()
    reporter.phase("statistics")
    worst = _start_worst_case(out_dir)  # runs beside the statistics, in its own process
    try:
        stats = compute_campaign_statistics(out_dir, progress=reporter.callback("statistics"))
        lines = list(summary_lines(stats))
        from .truncation import summary_line, write_truncation_check

        table, cfg, ids = write_truncation_check(out_dir)  # kept modes vs all, governing cases
        lines.append(summary_line(table, cfg, ids))
        lines.append(_worst_case(out_dir, stats, worst))
    finally:
        if worst is not None:  # after an error or Ctrl-C above: the child is stopped
            worst.close()
    done, planned = _case_counts(out_dir)
    if planned is not None and done < planned:
        lines.append(f"mcloads: PARTIAL statistics: {done} of {planned} planned cases completed "
                     "(the campaign is running or was interrupted; run `mcloads stats` again "
                     "later)")
    lines.append(f"mcloads: statistics in {out_dir / FILES['statistics']}")
    from .events import EVENTS

    event = EVENTS.get(_event(out_dir))
    for product in (event.products if event is not None else ()):  # e.g. T96 App. A
        path = product.write(out_dir)
        lines.append(f"mcloads: {product.label} in {path}")
    reporter.end()  # the phase line finished before the results are printed
    for line in lines:
        print(line)


def _smoke_campaign(out_dir: Path) -> bool:
    from .store import read_campaign_record

    rec = read_campaign_record(out_dir, require_record=False).get("mcloads", {})
    return isinstance(rec, dict) and bool(rec.get("smoke"))


def _start_worst_case(out_dir: Path):
    """The worst-on-worst reference's process (:class:`~mcloads.campaign.worst.WorstCaseProcess`),
    or None: a smoke campaign (no reference), a stored table still current, or a check that
    fails (e.g. the campaign record does not validate): :func:`_worst_case` then runs the
    reference in this process, which raises that error after the statistics, as before."""
    from .worst import WorstCaseProcess, stored_worst_case

    try:
        if _smoke_campaign(out_dir) or stored_worst_case(out_dir) is not None:
            return None
    except Exception:  # raised again by _worst_case, in its place
        return None
    return WorstCaseProcess(out_dir)


def _worst_case(out_dir: Path, stats, job=None) -> str:
    """The worst-on-worst reference (``DIR/worst_case.parquet``; not for smoke runs) and
    its CLI line. ``job``: the reference's process (:func:`_start_worst_case`), waited for
    here; without one (or when it died without an answer) it is computed or reused here."""
    from .worst import summary_line, write_worst_case

    if _smoke_campaign(out_dir):
        return ("mcloads: worst-on-worst reference: not run for a smoke campaign "
                "(`mcloads stats DIR` on a full run writes it)")
    out = job.result() if job is not None else None
    table, meta = out if out is not None else write_worst_case(out_dir)
    return summary_line(table, meta, stats.get("statistics") if isinstance(stats, dict) else None)


def _case_counts(out_dir: Path) -> tuple[int, int | None]:
    """(completed cases, planned cases or None when the record does not say)."""
    from .store import read_campaign_record
    from .store import CampaignStore

    done = len(CampaignStore(out_dir).completed_cases())
    camp = read_campaign_record(out_dir, require_record=False).get("campaign")
    planned = camp.get("cases") if isinstance(camp, dict) else None
    stopped = CampaignStore(out_dir).case_limit()  # an early stop plans the prefix [0, N_stop)
    if stopped is not None and isinstance(planned, int):
        planned = min(planned, stopped)
    return done, planned if isinstance(planned, int) else None


def _statistics_current(out_dir: Path) -> bool:
    """True when statistics.parquet was computed from the batches the directory holds now
    (a run extended or resumed with ``--no-report`` leaves it stale)."""
    from .store import CampaignStore, read_metadata

    path = out_dir / FILES["statistics"]
    if not path.exists():
        return False
    try:
        meta = read_metadata(path)
    except (OSError, ValueError):
        return False
    return meta.get("completed_batches") == sorted(CampaignStore(out_dir).completed_batches())


def _event(out_dir: Path) -> str:
    from .store import read_campaign_record

    try:
        record = read_campaign_record(out_dir, require_record=False)
    except InputError:
        return ""
    meta, camp = record.get("mcloads"), record.get("campaign")
    meta = meta if isinstance(meta, dict) else {}
    camp = camp if isinstance(camp, dict) else {}
    return meta.get("event", camp.get("event", ""))


def _report(out_dir: Path, html: bool, pdf: bool, reporter=None) -> None:
    """Make sure DIR holds what the report needs, then build it."""
    from .progress import NullReporter
    from .rerun import governing_cases, history_path, report_history_items, rerun_case
    from .store import CampaignStore

    reporter = reporter if reporter is not None else NullReporter()
    CampaignStore(out_dir).verify_parts()  # a damaged part: one message naming it (exit 2)
    if not _statistics_current(out_dir):
        _stats(out_dir, reporter)
    context = None
    todo = [case for case in governing_cases(out_dir)
            if not history_path(out_dir, case).exists()]
    keep = report_history_items(out_dir) if todo else None
    if todo:
        reporter.phase("reruns", total=len(todo))
    for k, case in enumerate(todo):
        if context is None:
            from .rerun import load_campaign_config
            from .runner import build_campaign_context

            context = build_campaign_context(load_campaign_config(out_dir))
        rerun_case(out_dir, case, context, items=keep)
        reporter.update(done=k + 1)
    reporter.end()
    try:
        from mcloads.reports.build import build_report
    except ImportError:
        print("mcloads: report builder not available", file=sys.stderr)
        return
    from .store import StoreWriteError

    try:
        paths = build_report(out_dir, html=html, pdf=pdf, on_phase=reporter.phase)
    except OSError as exc:  # disk full: one message naming the file (the old one is kept)
        raise StoreWriteError(exc.filename or out_dir, exc) from None
    reporter.end()  # (not on a failure: the phase did not finish)
    for kind, path in paths.items():
        what = "concurrent load sets" if kind == "concurrent" else f"{kind} report"
        print(f"mcloads: {what}: {path}")


def _require_campaign_dir(path: Path) -> None:
    """InputError unless ``path`` is a campaign directory (a readable campaign record)."""
    from .store import read_campaign_record

    read_campaign_record(path)


def _cmd_stats(args, parser) -> int:
    reporter = _reporter(args)
    try:
        _require_campaign_dir(args.dir)
        _stats(args.dir, reporter)
    except BaseException:
        reporter.clear()
        raise
    reporter.summary()
    return 0


def _cmd_rerun(args, parser) -> int:
    from .rerun import EXIT_NOT_REPRODUCED, rerun_case

    result = rerun_case(args.dir, args.case_id)
    for line in result.lines():
        print(line, file=sys.stdout if result.reproduced or not line.startswith(
            "mcloads: error:") else sys.stderr)
    return 0 if result.reproduced else EXIT_NOT_REPRODUCED


def _cmd_report(args, parser) -> int:
    _require_campaign_dir(args.dir)
    if not _case_counts(args.dir)[0]:
        raise InputError(str(args.dir), "a campaign directory with completed cases to report",
                         "no completed case")
    html, pdf = (True, True) if not (args.html or args.pdf) else (args.html, args.pdf)
    reporter = _reporter(args)
    try:
        _report(args.dir, html=html, pdf=pdf, reporter=reporter)
    except BaseException:
        reporter.clear()
        raise
    reporter.summary()
    return 0


def _cmd_status(args, parser) -> int:
    from .status import campaign_status

    for line in campaign_status(args.dir):
        print(line)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
