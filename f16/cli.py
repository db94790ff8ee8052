"""The ``f16-robust`` command (also ``python -m f16``).

Every flag and the output folder are checked before any work: a bad one ends the
command with one line on stderr and exit status 2, no traceback.  A toolkit error
during a run (a `robustlmi.RobustLMIError`, a failed trim, a file-system
error) ends it with one line and status 1; Ctrl-C with status 130, keeping the
stages already finished (``--resume`` reuses them).

``--workers N`` / ``--scheduler ADDR`` are parsed and checked here and passed on
to the command as ``workers=`` / ``scheduler=``. The two commands write to different
default folders: ``reproduce`` to ``out``, ``study`` to ``out_study``.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import re
import signal
import sys
import tempfile
from importlib import metadata
from pathlib import Path

from robustlmi.checks import nonnegative_int, positive_int
from robustlmi.errors import InputError, RobustLMIError
from robustlmi.parallel import executor_spec

from .aircraft.trim import TrimError
from .aircraft.uncertainty import UNCERTAIN_COEFFICIENTS
from .driver import OutputFolderError, claim_folder
from .paper import pipeline as paper_pipeline
from .study import pipeline as study_pipeline

EXIT_FAILED = 1
"""Exit status of a run that failed (or a command that is not available)."""
EXIT_USAGE = 2
"""Exit status of a bad argument or output folder."""
EXIT_INTERRUPTED = 130
"""Exit status after Ctrl-C."""

MAX_WORKERS_PER_CPU = 8
"""``--workers`` may be at most this many times the machine's CPU count."""

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


class CommandError(Exception):
    """A one-line complaint of the command; ``status`` is its exit status."""

    def __init__(self, message: str, status: int = EXIT_FAILED) -> None:
        super().__init__(message)
        self.status = status


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (no usage block) and raise."""

    def error(self, message: str):
        raise CommandError(f"{self.prog}: error: {message} (see {self.prog} --help)", EXIT_USAGE)


# ------------------------------------------------------------------ argument types
def _checked(check, name: str, value):
    """Apply one of robustlmi's argument checks, as an argparse type error."""
    try:
        return check(name, value)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _integer(text: str, expected: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None


def seed(text: str) -> int:
    """``--seed``: an integer >= 0."""
    return _checked(nonnegative_int, "the seed", _integer(text, "an integer >= 0"))


def gamma_factor(text: str) -> float:
    """``--gamma-factor``: a finite number > 1 (the design γ must exceed the nominal γ*)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number > 1, got {text!r}") from None
    if not math.isfinite(value) or value <= 1.0:
        raise argparse.ArgumentTypeError(
            f"expected a finite number > 1 (the design γ is this multiple of the nominal "
            f"minimum γ*, which no robust design can reach), got {text!r}")
    return value


def workers(text: str) -> int:
    """``--workers``: a positive integer, at most MAX_WORKERS_PER_CPU per CPU."""
    value = _checked(positive_int, "the number of workers", _integer(text, "a positive integer"))
    limit = MAX_WORKERS_PER_CPU * (os.cpu_count() or 1)
    if value > limit:
        raise argparse.ArgumentTypeError(
            f"expected at most {limit} workers ({MAX_WORKERS_PER_CPU} per CPU of this machine; "
            f"use --scheduler for a cluster), got {value}")
    return value


def scheduler(text: str) -> str:
    """``--scheduler``: a Dask scheduler address ``tcp://host:port`` (or ``tls://``)."""
    try:
        return executor_spec(scheduler=text).scheduler
    except InputError:
        raise argparse.ArgumentTypeError(
            f"expected a scheduler address tcp://host:port (port 1-65535), got {text!r}"
        ) from None


def coefficient_names(text: str) -> tuple[str, ...]:
    """``--coefficients``: comma-separated names, each once."""
    names = tuple(part.strip() for part in text.split(","))
    bad = [n for n in names if not _NAME.match(n)]
    if not text.strip() or bad:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated coefficient names (e.g. Cmq,Czq), got {text!r}")
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise argparse.ArgumentTypeError(f"each coefficient once; {', '.join(twice)} repeated")
    unknown = [n for n in names if n not in UNCERTAIN_COEFFICIENTS]
    if unknown:
        raise argparse.ArgumentTypeError(f"unknown coefficient(s) {', '.join(unknown)}; "
                                         f"known: {', '.join(UNCERTAIN_COEFFICIENTS)}")
    return names


def out_dir(text: str) -> Path:
    """``--out``: a non-empty path (checked further by `check_output_folder`)."""
    if not text.strip() or "\0" in text:
        raise argparse.ArgumentTypeError(f"expected a folder path, got {text!r}")
    return Path(text).expanduser()


# ---------------------------------------------------------------------- the parser
def _version() -> str:
    try:
        return metadata.version("robustlmi")
    except metadata.PackageNotFoundError:
        return "unknown (not installed)"


def _common(sub: argparse.ArgumentParser, default_out: str) -> None:
    sub.add_argument("--quick", action="store_true",
                     help="smaller Monte Carlo and simulation samples, for a fast check")
    sub.add_argument("--out", type=out_dir, default=Path(default_out),
                     help=f"output folder (default: {default_out})")
    sub.add_argument("--seed", type=seed, default=2011,
                     help="master random seed, an integer >= 0 (default: 2011)")
    sub.add_argument("--resume", action="store_true",
                     help="reuse the stages an earlier run finished in --out")
    quiet = sub.add_mutually_exclusive_group()
    quiet.add_argument("--no-progress", action="store_true",
                       help="hide the progress bars (the stage lines stay)")
    quiet.add_argument("--quiet", action="store_true",
                       help="print nothing but errors (no bars, no stage lines)")
    parallel = sub.add_mutually_exclusive_group()
    parallel.add_argument("--workers", type=workers, metavar="N",
                          help="run the parallel parts on N local processes")
    parallel.add_argument("--scheduler", type=scheduler, metavar="ADDR",
                          help="run the parallel parts on a running Dask scheduler "
                               "(tcp://host:port)")


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser (its errors raise `CommandError`)."""
    parser = _Parser(
        prog="f16-robust",
        description="Probabilistic robust LPV control of the F-16: the paper's section IV "
                    "(reproduce) and the many-coefficient study (study).",
    )
    parser.add_argument("--version", action="version",
                        version=f"%(prog)s {_version()} (robustlmi + f16)")
    sub = parser.add_subparsers(dest="command", required=True, metavar="{reproduce,study}")
    rep = sub.add_parser("reproduce", help="run the section IV pipeline and write a report")
    _common(rep, paper_pipeline.DEFAULT_OUT)
    rep.add_argument("--gamma-factor", type=gamma_factor, default=None, metavar="F",
                     help="design γ as a multiple F > 1 of the nominal γ* "
                          "(default 60/48.47 = 1.238)")
    rep.add_argument("--rate-bounded", action="store_true",
                     help="also compare the constant Lyapunov pair with a rate-bounded "
                          "parameter-dependent one {1, V, alpha} (an extra stage and report "
                          "section; minutes)")
    stu = sub.add_parser("study", help="many uncertain coefficients at once: randomized vs "
                                       "deterministic robust design")
    _common(stu, study_pipeline.DEFAULT_OUT)
    stu.add_argument("--coefficients", type=coefficient_names, metavar="NAME,NAME,...",
                     help="the uncertain coefficients to study (default: all)")
    return parser


# --------------------------------------------------------------- the output folder
def check_output_folder(out: Path, command: str | None = None) -> Path:
    """Create ``out`` if needed and check that the run can write everything it writes, and
    (given ``command``) that no other command wrote it (`f16.driver.folder_owner`).

    Raises
    ------
    CommandError
        With one line naming the problem (exit status 2).
    """
    def fail(why: str) -> CommandError:
        return CommandError(f"f16-robust: error: --out {str(out)!r}: {why}", EXIT_USAGE)

    if out.exists() and not out.is_dir():
        raise fail("exists and is not a folder")
    if command is not None:
        try:
            claim_folder(out, command, write=False)
        except OutputFolderError as exc:
            raise CommandError(f"f16-robust: error: {exc}", EXIT_USAGE) from None
    ancestor = out
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if ancestor.exists() and not ancestor.is_dir():
        raise fail(f"{str(ancestor)!r} is a file, not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise fail(f"cannot be created ({exc.strerror or exc})") from None
    _check_contents(out, fail)
    for folder in (out, out / "figures", out / "stages"):
        if folder.is_dir():
            try:
                with tempfile.TemporaryFile(dir=folder):
                    pass
            except OSError as exc:
                raise fail(f"{str(folder)!r} is not writable ({exc.strerror or exc})") from None
    return out


def _check_contents(out: Path, fail) -> None:
    """Refuse what is in the way inside ``out``: a file where the run writes a folder, a
    folder where it writes a file (the reports, a stage)."""
    for name in ("figures", "stages"):
        if (out / name).exists() and not (out / name).is_dir():
            raise fail(f"{name!r} inside it is a file; the run writes a folder there")
    for name in ("report.md", "report.json"):
        if (out / name).is_dir():
            raise fail(f"{name!r} inside it is a folder; the run writes a file there")
    for stage in sorted((out / "stages").glob("*.npz")) if (out / "stages").is_dir() else ():
        if stage.is_dir():
            raise fail(f"'stages/{stage.name}' inside it is a folder; the run writes a stage "
                       "file there")


# ---------------------------------------------------------------------- the commands
def _parallel(args: argparse.Namespace) -> dict:
    """``workers=`` and ``scheduler=`` of the command (None where not given)."""
    return {"workers": args.workers, "scheduler": args.scheduler}


@contextlib.contextmanager
def _tidy_on_failure(out: Path):
    """Remove ``out`` (and its ``stages``/``figures``) again if this command created it and
    the run failed before writing anything there."""
    created = not out.exists()
    try:
        yield
    except BaseException:
        if created:
            for folder in (out / "stages", out / "figures", out):
                with contextlib.suppress(OSError):
                    folder.rmdir()  # only if empty
        raise


def _run_reproduce(args: argparse.Namespace) -> int:
    with _tidy_on_failure(args.out):
        return _reproduce(args)


def _run_study(args: argparse.Namespace) -> int:
    with _tidy_on_failure(args.out):
        return _study(args)


def _reproduce(args: argparse.Namespace) -> int:
    parallel = _parallel(args)
    out = check_output_folder(args.out, "reproduce")
    config = paper_pipeline.ReproduceConfig.make(
        quick=args.quick, seed=args.seed, gamma_factor=args.gamma_factor,
        rate_bounded=args.rate_bounded)
    report = paper_pipeline.reproduce(
        config, out=out, resume=args.resume, progress=not (args.no_progress or args.quiet),
        verbose=not args.quiet, **parallel)
    if not args.quiet:
        print(f"report written to {report['paths']['report_md']}")
    return 0


def _study(args: argparse.Namespace) -> int:
    parallel = _parallel(args)
    out = check_output_folder(args.out, "study")
    config = study_pipeline.StudyConfig.make(quick=args.quick, seed=args.seed,
                                             coefficients=args.coefficients)
    study_pipeline.study(config, out=out, resume=args.resume,
                         progress=not (args.no_progress or args.quiet), verbose=not args.quiet,
                         **parallel)
    if not args.quiet:
        print(f"report written to {out / 'report.md'}")
    return 0


COMMANDS = {"reproduce": _run_reproduce, "study": _run_study}
"""Subcommand name -> function taking the parsed arguments and returning the exit status."""


SIGNALLED: list[int] = []
"""The interrupt signals this process has received (`_interrupt` appends them)."""


def _interrupt(signum, frame) -> None:
    """SIGTERM and SIGINT as Ctrl-C: the run stops its worker processes and keeps its finished
    stages. The signal is remembered in `SIGNALLED`: a KeyboardInterrupt raised inside a
    library's C callback can be swallowed there and surface later as another error (numba's
    compiler, interrupted in its object-cache callback, then fails with a RuntimeError), and
    the run still ends as interrupted."""
    SIGNALLED.append(signum)
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the process exit status (SIGTERM and SIGINT are handled as an
    interrupt while it runs; the previous handlers are restored when it returns)."""
    SIGNALLED.clear()
    previous = {}
    with contextlib.suppress(ValueError):  # only the main thread may set a handler
        for sig in (signal.SIGTERM, signal.SIGINT):
            previous[sig] = signal.signal(sig, _interrupt)
    try:
        return _run(argv)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _run(argv: list[str] | None) -> int:
    """Parse ``argv``, run its command, and turn what it raises into an exit status."""
    try:
        args = build_parser().parse_args(argv)
        return COMMANDS[args.command](args)
    except SystemExit as exc:  # --help and --version
        return int(exc.code or 0)
    except KeyboardInterrupt:
        return _interrupted()
    except Exception as exc:
        return _interrupted() if SIGNALLED else _failed(exc)


def _interrupted() -> int:
    print("f16-robust: interrupted; finished stages are saved, rerun with --resume",
          file=sys.stderr)
    return EXIT_INTERRUPTED


def _failed(exc: Exception) -> int:
    """The exit status and one line for the errors the CLI reports; any other is raised."""
    if isinstance(exc, CommandError):
        print(_one_line(str(exc)), file=sys.stderr)
        return exc.status
    if isinstance(exc, RobustLMIError | TrimError):
        print(_one_line(f"f16-robust: error: {type(exc).__name__}: {exc}"), file=sys.stderr)
    elif isinstance(exc, MemoryError):
        print("f16-robust: error: out of memory", file=sys.stderr)
    elif isinstance(exc, OSError):
        print(_one_line(f"f16-robust: error: {exc}"), file=sys.stderr)
    else:
        raise exc
    return EXIT_FAILED


def _one_line(text: str) -> str:
    return " ".join(text.split())


if __name__ == "__main__":
    raise SystemExit(main())
