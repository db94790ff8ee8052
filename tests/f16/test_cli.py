"""The f16-robust command: every flag and the output folder checked before any work, one line.

In-process tests replace ``f16.paper.pipeline.reproduce`` by a recorder, so no stage runs: they
check what the command refuses (exit status 2, one stderr line, nothing run, no folder made)
and what it passes on.  A few subprocess runs check the same from a real process.
"""

from __future__ import annotations

import importlib
import inspect
import os
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

import pytest

import f16
import robustlmi as rl
from f16 import cli
from f16.aircraft.trim import TrimError

REPRODUCE = importlib.import_module("f16.paper.pipeline")  # the module of f16.reproduce


class Recorder:
    """Stands in for f16.paper.pipeline.reproduce: records its arguments, returns a report."""

    def __init__(self, raises: BaseException | None = None) -> None:
        self.calls: list[tuple] = []
        self.raises = raises

    def __call__(self, config, *, out, resume, progress, verbose, workers, scheduler):
        self.calls.append((config, out, resume, progress, verbose))
        self.parallel = (workers, scheduler)
        if self.raises is not None:
            raise self.raises
        return {"paths": {"report_md": str(out / "report.md")}}


@pytest.fixture
def recorder(monkeypatch):
    rec = Recorder()
    monkeypatch.setattr(REPRODUCE, "reproduce", rec)
    return rec


def run(capsys, *argv):
    status = cli.main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


def assert_one_line(err: str, *words: str) -> None:
    assert err.count("\n") == 1 and err.endswith("\n"), err
    assert "Traceback" not in err
    for word in words:
        assert word in err, (word, err)


BAD_FLAGS = [
    (["reproduce", "--seed", "-1"], "--seed"),
    (["reproduce", "--seed", "7.5"], "--seed"),
    (["reproduce", "--seed", "seven"], "--seed"),
    (["reproduce", "--seed", ""], "--seed"),
    (["reproduce", "--gamma-factor", "0"], "--gamma-factor"),
    (["reproduce", "--gamma-factor", "nan"], "--gamma-factor"),
    (["reproduce", "--gamma-factor", "-inf"], "--gamma-factor"),
    (["reproduce", "--gamma-factor", "0.99"], "--gamma-factor"),
    (["reproduce", "--gamma-factor", "1e400"], "--gamma-factor"),
    (["reproduce", "--gamma-factor", "big"], "--gamma-factor"),
    (["reproduce", "--out", ""], "--out"),
    (["reproduce", "--out", "   "], "--out"),
    (["reproduce", "--workers", "0"], "--workers"),
    (["reproduce", "--workers", "-3"], "--workers"),
    (["reproduce", "--workers", "two"], "--workers"),
    (["reproduce", "--workers", "1.0"], "--workers"),
    (["reproduce", "--workers", str(10**9)], "--workers"),
    (["reproduce", "--scheduler", "127.0.0.1:8786"], "--scheduler"),
    (["reproduce", "--scheduler", "tcp://host"], "--scheduler"),
    (["reproduce", "--scheduler", "tcp://host:70000"], "--scheduler"),
    (["reproduce", "--scheduler", "http://host:8786"], "--scheduler"),
    (["reproduce", "--workers", "2", "--scheduler", "tcp://h:1"], "not allowed"),
    (["reproduce", "--quiet", "--no-progress"], "not allowed"),
    (["reproduce", "--resume=yes"], "--resume"),
    (["reproduce", "--rate-bounded=yes"], "--rate-bounded"),
    (["study", "--rate-bounded"], "unrecognized"),
    (["reproduce", "--frobnicate"], "unrecognized"),
    (["reproduce", "now"], "unrecognized"),
    (["study", "--coefficients", ""], "--coefficients"),
    (["study", "--coefficients", "Cmq,Cmq"], "repeated"),
    (["study", "--coefficients", "Cmq,,Czq"], "--coefficients"),
    (["study", "--coefficients", "C m q"], "--coefficients"),
    (["study", "--gamma-factor", "2"], "unrecognized"),
    (["study", "--seed", "-5"], "--seed"),
    (["replay"], "invalid choice"),
    ([], "required"),
]


@pytest.mark.parametrize(("argv", "word"), BAD_FLAGS, ids=lambda v: " ".join(v) or "none"
                         if isinstance(v, list) else None)
def test_bad_flags_end_in_one_line_before_any_work(capsys, recorder, tmp_path, monkeypatch,
                                                   argv, word):
    monkeypatch.chdir(tmp_path)
    status, out, err = run(capsys, *argv)
    assert status == cli.EXIT_USAGE and out == ""
    assert_one_line(err, word, "error")
    assert recorder.calls == [] and list(tmp_path.iterdir()) == []  # nothing run, nothing made


def _out_cases(tmp_path):
    (tmp_path / "a_file").write_text("x")
    for name, inner, kind in (("figures_file", "figures", "file"),
                              ("stages_file", "stages", "file"),
                              ("report_dir", "report.md", "dir")):
        (tmp_path / name).mkdir()
        target = tmp_path / name / inner
        target.mkdir() if kind == "dir" else target.write_text("x")
    return {
        "a file": (tmp_path / "a_file", "not a folder"),
        "below a file": (tmp_path / "a_file" / "sub", "is a file"),
        "figures is a file": (tmp_path / "figures_file", "'figures'"),
        "stages is a file": (tmp_path / "stages_file", "'stages'"),
        "report.md is a folder": (tmp_path / "report_dir", "'report.md'"),
    }


@pytest.mark.parametrize("case", ["a file", "below a file", "figures is a file",
                                  "stages is a file", "report.md is a folder"])
def test_bad_output_folders_end_in_one_line(capsys, recorder, tmp_path, case):
    out_dir, word = _out_cases(tmp_path)[case]
    status, out, err = run(capsys, "reproduce", "--out", str(out_dir))
    assert status == cli.EXIT_USAGE and out == ""
    assert_one_line(err, "--out", word)
    assert recorder.calls == []


def test_unwritable_output_folder(capsys, recorder, tmp_path):
    if os.geteuid() == 0:  # root writes through permissions; /proc refuses new files
        folder = "/proc"
    else:
        folder = tmp_path / "locked"
        folder.mkdir()
        folder.chmod(0o500)
    status, _, err = run(capsys, "reproduce", "--out", str(folder))
    assert status == cli.EXIT_USAGE
    assert_one_line(err, "--out", "not writable")
    assert recorder.calls == []


def test_uncreatable_output_folder(capsys, recorder):
    status, _, err = run(capsys, "reproduce", "--out", "/proc/f16-robust-test/out")
    assert status == cli.EXIT_USAGE
    assert_one_line(err, "--out", "cannot be created")


@pytest.mark.parametrize(("flags", "progress", "verbose", "prints"), [
    ([], True, True, True),
    (["--no-progress"], False, True, True),
    (["--quiet"], False, False, False),
])
def test_flags_are_passed_on(capsys, recorder, tmp_path, flags, progress, verbose, prints):
    out_dir = tmp_path / "new" / "run"
    status, out, err = run(capsys, "reproduce", "--quick", "--seed", "7", "--resume",
                           "--gamma-factor", "1.5", "--out", str(out_dir), *flags)
    assert status == 0 and err == ""
    [(config, out_arg, resume, prog, verb)] = recorder.calls
    assert (config.quick, config.seed, config.gamma_factor) == (True, 7, 1.5)
    assert config.n_mc == REPRODUCE.ReproduceConfig.make(quick=True).n_mc
    assert out_arg == out_dir and out_dir.is_dir() and resume is True
    assert (prog, verb) == (progress, verbose)
    assert (out == f"report written to {out_dir / 'report.md'}\n") if prints else out == ""


def test_defaults(capsys, recorder, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert run(capsys, "reproduce")[0] == 0
    [(config, out_arg, resume, _, _)] = recorder.calls
    assert config == REPRODUCE.ReproduceConfig() and out_arg.name == "out" and not resume
    assert recorder.parallel == (None, None)  # serial unless asked
    assert config.rate_bounded is False  # the optional stage only on request


def test_rate_bounded_flag_selects_the_stage_not_the_other_settings(capsys, recorder, tmp_path):
    assert run(capsys, "reproduce", "--quick", "--rate-bounded", "--out", str(tmp_path))[0] == 0
    [(config, *_)] = recorder.calls
    plain = REPRODUCE.ReproduceConfig.make(quick=True)
    assert config.rate_bounded is True and config.quick is True
    assert config.stage_key() == plain.stage_key()  # the other stages are reused either way
    assert config != plain


@pytest.mark.parametrize("error", [
    rl.SolverError("Clarabel failed\non the nominal SDP"),
    rl.InputError("a bad value found late"),
    TrimError("no trim at V = 90 ft/s"),
    OSError(28, "No space left on device"),
    MemoryError(),
])
def test_errors_during_a_run_end_in_one_line(capsys, monkeypatch, tmp_path, error):
    monkeypatch.setattr(REPRODUCE, "reproduce", Recorder(raises=error))
    status, _, err = run(capsys, "reproduce", "--out", str(tmp_path))
    assert status == cli.EXIT_FAILED
    assert_one_line(err, "error")


def test_interrupt_keeps_the_stages_and_says_so(capsys, monkeypatch, tmp_path):
    monkeypatch.setattr(REPRODUCE, "reproduce", Recorder(raises=KeyboardInterrupt()))
    status, _, err = run(capsys, "reproduce", "--out", str(tmp_path))
    assert status == cli.EXIT_INTERRUPTED
    assert_one_line(err, "--resume")


def test_version(capsys):
    status, out, err = run(capsys, "--version")
    assert status == 0 and err == ""
    assert out.startswith("f16-robust ") and metadata.version("robustlmi") in out


def test_study_arguments_reach_the_study(capsys, monkeypatch, tmp_path):
    import f16.study.pipeline as study_module

    calls = []

    def fake_study(config, *, out, resume, progress, verbose, workers=None, scheduler=None):
        calls.append((config, out, resume, progress, verbose, workers, scheduler))
        return {}

    monkeypatch.setattr(study_module, "study", fake_study)
    status, out, _ = run(capsys, "study", "--quick", "--out", str(tmp_path / "s"),
                         "--coefficients", "Cmq,Czq", "--workers", "2", "--seed", "7",
                         "--resume", "--no-progress")
    assert status == 0 and "report written" in out
    config, folder, resume, progress, verbose, workers, scheduler = calls[0]
    assert config.coefficients == ("Cmq", "Czq") and config.quick and config.seed == 7
    assert config.p_values == (1, 2)
    assert (folder, resume, progress, verbose) == (tmp_path / "s", True, False, True)
    assert (workers, scheduler) == (2, None)


def test_the_two_commands_have_different_default_folders(capsys, monkeypatch, tmp_path):
    import f16.study.pipeline as study_module

    seen = []
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(study_module, "study", lambda config, *, out, **_: seen.append(out))
    assert run(capsys, "study", "--quick")[0] == 0
    assert seen == [Path("out_study")] and (tmp_path / "out_study").is_dir()
    # the functions' defaults are the commands'
    assert inspect.signature(f16.study.study).parameters["out"].default == "out_study"
    assert inspect.signature(f16.reproduce).parameters["out"].default == "out"


def test_parallel_flags_are_passed_on(capsys, monkeypatch, tmp_path):
    calls = []

    def parallel_reproduce(config, *, out, resume, progress, verbose, workers=None,
                           scheduler=None):
        calls.append((workers, scheduler))
        return {"paths": {"report_md": "r.md"}}

    monkeypatch.setattr(REPRODUCE, "reproduce", parallel_reproduce)
    for flags in (["--workers", "3"], ["--scheduler", "tcp://[::1]:8786"],
                  ["--scheduler", "tls://node-7.lan:1"]):
        assert run(capsys, "reproduce", "--out", str(tmp_path), *flags)[0] == 0
    assert calls == [(3, None), (None, "tcp://[::1]:8786"), (None, "tls://node-7.lan:1")]


def test_help_names_every_flag(capsys):
    status, out, _ = run(capsys, "reproduce", "--help")
    assert status == 0
    for flag in ("--quick", "--out", "--seed", "--resume", "--gamma-factor", "--no-progress",
                 "--quiet", "--workers", "--scheduler"):
        assert flag in out


@pytest.mark.parametrize("argv", [
    ["reproduce", "--seed", "-1"],
    ["reproduce", "--gamma-factor", "0"],
    ["reproduce", "--out", "{file}"],
    ["study", "--coefficients", ","],
])
def test_a_real_process_prints_one_line_and_no_traceback(tmp_path, argv):
    target = tmp_path / "a_file"
    target.write_text("x")
    argv = [a.replace("{file}", str(target)) for a in argv]
    proc = subprocess.run([sys.executable, "-m", "f16", *argv], capture_output=True, text=True,
                          cwd=tmp_path, timeout=120)
    assert proc.returncode == cli.EXIT_USAGE and proc.stdout == ""
    assert_one_line(proc.stderr, "error")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]


def test_an_interrupt_a_library_swallowed_still_ends_as_an_interrupt(monkeypatch, capsys):
    """A KeyboardInterrupt raised inside a C callback is swallowed there (ctypes does) and the
    library fails later with another error (numba's compiler: a RuntimeError): the run still
    ends as interrupted, with its one line. Without a signal the same error is not hidden,
    and the process's own signal handlers are back once `main` returns."""
    import signal

    def swallowed(args):
        try:
            os.kill(os.getpid(), signal.SIGTERM)  # the real signal, through the handler
            time.sleep(1.0)
        except KeyboardInterrupt:
            pass
        raise RuntimeError("no compiled object yet for <Library 'assemble'>")

    def failing(args):
        raise RuntimeError("a plain bug")

    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    monkeypatch.setitem(cli.COMMANDS, "reproduce", swallowed)
    assert cli.main(["reproduce", "--quick"]) == cli.EXIT_INTERRUPTED
    assert capsys.readouterr().err.startswith("f16-robust: interrupted;")
    monkeypatch.setitem(cli.COMMANDS, "reproduce", failing)
    with pytest.raises(RuntimeError, match="a plain bug"):
        cli.main(["reproduce", "--quick"])
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
