"""Hostile cases of the command line and its run driver (issue 24): two commands in one
folder, a FIFO or a folder where a stage file belongs, a --scheduler where something other
than Dask answers. Each ends in one line (or a recovered run), quickly, with nothing lost and
nothing left behind."""

from __future__ import annotations

import contextlib
import http.server
import json
import os
import socket
import socketserver
import threading
from dataclasses import dataclass
from pathlib import Path

import pytest

from f16 import cli
from f16.driver import (
    MANIFEST,
    OutputFolderError,
    StageStore,
    claim_folder,
    folder_owner,
    run_command,
)
from robustlmi import parallel


def run(capsys, *argv):
    status = cli.main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


def assert_one_line(err: str, *words: str) -> None:
    assert err.count("\n") == 1 and err.endswith("\n"), err
    assert "Traceback" not in err
    for word in words:
        assert word in err, (word, err)


@dataclass(frozen=True)
class _Config:
    seed: int = 0


def _tiny(out: Path, command: str, **kw) -> dict:
    """The driver with one trivial stored stage: what either command writes, in a second."""
    def stages(ctx):
        return {"value": ctx.cached("one", lambda: {"x": 1.0})["x"]}
    return run_command(_Config(), stages, lambda report: "# report\n", 1, command=command,
                       out=out, resume=kw.pop("resume", False), progress=False, verbose=False,
                       workers=None, scheduler=kw.pop("scheduler", None))


# ------------------------------------------------------------------ item 3: one folder each
def test_a_folder_is_claimed_by_the_command_that_wrote_it(tmp_path):
    out = tmp_path / "out"
    report = _tiny(out, "reproduce")
    assert report["command"] == "reproduce"
    assert json.loads((out / MANIFEST).read_text())["command"] == "reproduce"
    assert folder_owner(out) == "reproduce"
    before = {p.name: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    with pytest.raises(OutputFolderError, match="holds the output of 'f16-robust reproduce'"):
        _tiny(out, "study")
    assert {p.name: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    assert _tiny(out, "reproduce", resume=True)["value"] == 1.0  # its own command goes on


@pytest.mark.parametrize(("first", "second"), [("reproduce", "study"), ("study", "reproduce")])
def test_the_cli_refuses_the_other_commands_folder_before_any_work(capsys, tmp_path,
                                                                    monkeypatch, first, second):
    out = tmp_path / "shared"
    out.mkdir()
    (out / MANIFEST).write_text(json.dumps({"command": first}))
    called = []
    monkeypatch.setattr(cli.paper_pipeline, "reproduce", lambda *a, **k: called.append(1))
    monkeypatch.setattr(cli.study_pipeline, "study", lambda *a, **k: called.append(1))
    status, stdout, err = run(capsys, second, "--quick", "--out", str(out))
    assert status == cli.EXIT_USAGE and stdout == "" and called == []
    assert_one_line(err, f"'f16-robust {first}'", "--out")
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST]


@pytest.mark.parametrize(("report", "owner"), [({"rows": [], "doublet": {}}, "study"),
                                               ({"paper": {}, "nominal": {}}, "reproduce"),
                                               ({"command": "study"}, "study"),
                                               ({"other": 1}, None)])
def test_a_folder_from_before_manifests_is_recognised_by_its_report(tmp_path, report, owner):
    (tmp_path / "report.json").write_text(json.dumps(report))
    assert folder_owner(tmp_path) == owner


def test_damaged_manifests_and_new_folders_belong_to_nobody(tmp_path):
    assert folder_owner(tmp_path / "missing") is None
    (tmp_path / MANIFEST).write_text("{not json")
    assert folder_owner(tmp_path) is None
    claim_folder(tmp_path, "study", write=False)  # no error, nothing written
    assert (tmp_path / MANIFEST).read_text() == "{not json"


# ---------------------------------------------------------------- item 15: stage file kinds
def test_a_fifo_in_place_of_a_stage_file_is_set_aside_without_blocking(tmp_path):
    logged: list[str] = []
    store = StageStore(tmp_path, {"k": 1}, resume=True, log=logged.append)
    store.save("nominal", {"x": 1.0})
    fifo = store.path("nominal")
    fifo.unlink()
    os.mkfifo(fifo)
    result: list = []
    worker = threading.Thread(target=lambda: result.append(store.load("nominal")), daemon=True)
    worker.start()
    worker.join(timeout=20)
    assert not worker.is_alive(), "load() blocked on the FIFO"
    assert result == [None]
    assert "not a regular file" in logged[0] and "moved to nominal.npz.damaged" in logged[0]
    store.save("nominal", {"x": 2.0})
    assert store.load("nominal")["x"] == 2.0


def test_a_folder_in_place_of_a_stage_file_is_refused_by_the_cli(capsys, tmp_path):
    (tmp_path / "stages" / "nominal.npz").mkdir(parents=True)
    status, _, err = run(capsys, "reproduce", "--quick", "--out", str(tmp_path))
    assert status == cli.EXIT_USAGE
    assert_one_line(err, "'stages/nominal.npz'", "folder")


# ---------------------------------------------------- items 10 and 14: not Dask at --scheduler
@contextlib.contextmanager
def _garbage_listener():
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen()
    srv.settimeout(0.2)
    stop = threading.Event()

    def serve():
        while not stop.is_set():
            try:
                conn, _ = srv.accept()
            except OSError:
                continue
            with conn:
                conn.sendall(b"\xff" * 64)  # Dask would try to allocate 2^64 - 1 bytes
                stop.wait(2.0)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield f"tcp://127.0.0.1:{srv.getsockname()[1]}"
    finally:
        stop.set()
        thread.join()
        srv.close()


@contextlib.contextmanager
def _http_server():
    httpd = socketserver.TCPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"tcp://127.0.0.1:{httpd.server_address[1]}"
    finally:
        httpd.shutdown()
        httpd.server_close()
        thread.join()


@pytest.mark.parametrize(("server", "words"), [
    (_garbage_listener, ("ParallelError", "not as a Dask scheduler")),
    (_http_server, ("ParallelError", "did not answer within 0.5 s")),
], ids=["arbitrary-bytes", "http-server"])
@pytest.mark.parametrize("command", ["reproduce", "study"])
def test_a_scheduler_that_is_not_dask_ends_in_one_line_and_leaves_nothing(
        capsys, tmp_path, monkeypatch, server, words, command):
    pytest.importorskip("distributed")
    monkeypatch.setattr(parallel, "CONNECT_TIMEOUT", 0.5)
    out = tmp_path / "new"
    with server() as address:
        status, stdout, err = run(capsys, command, "--quick", "--out", str(out),
                                  "--scheduler", address)
    assert status == cli.EXIT_FAILED and stdout == ""
    assert_one_line(err, *words, address)
    assert not out.exists()  # no empty stages/ (or folder) left behind


def test_a_scheduler_failure_keeps_an_existing_folder_as_it_was(capsys, tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    _tiny(tmp_path, "reproduce")
    before = sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*"))
    with _garbage_listener() as address:
        status, _, err = run(capsys, "reproduce", "--quick", "--out", str(tmp_path),
                             "--scheduler", address)
    assert status == cli.EXIT_FAILED
    assert_one_line(err, "ParallelError")
    assert sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*")) == before


# ------------------------------------------- "a time that includes a one-off compile" (issue 24)
def _fresh_kernel():
    import numba

    @numba.njit(cache=False)
    def twice_plus_one(x):
        return 2 * x + 1

    return twice_plus_one


def test_compiling_counts_a_jit_compile_once_and_a_warm_call_not_at_all():
    from f16.driver.run import compiling

    kernel = _fresh_kernel()
    value, first = compiling(lambda: kernel(3))
    assert value == 7 and first > 0.0
    value, again = compiling(lambda: kernel(4))
    assert value == 9 and again == 0.0


def test_a_stage_line_and_the_report_say_when_a_time_includes_a_compile(tmp_path, capsys):
    import importlib.util

    from f16.driver import Context
    from f16.paper.report import render_markdown

    ctx = Context(_Config(), StageStore(tmp_path, {}, resume=False), tmp_path, progress=False)
    kernel = _fresh_kernel()
    ctx.run("ellipsoid", lambda: kernel(1))
    jit = ctx.compile_seconds["ellipsoid"]
    assert 0 < jit <= ctx.timings["ellipsoid"]
    if jit >= 0.05:
        assert "one-off" in capsys.readouterr().err
    spec = importlib.util.spec_from_file_location(
        "_report_tests", Path(__file__).with_name("test_report.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    report = module._minimal_report()
    report["stages"]["ellipsoid"] = {"seconds": 7.66, "compile_seconds": 6.9, "stored": True,
                                     "reused": False, "status": "feasible", "warnings": []}
    text = render_markdown(report)
    assert "| ellipsoid | 7.66 (incl. 6.9 s compile) |" in text
    assert "one-off numba JIT compile" in text
    report["stages"]["ellipsoid"]["compile_wait_seconds"] = 0.5
    assert ("| ellipsoid | 7.66 (incl. 6.9 s compile, 0.5 s waiting for the background "
            "compile) |") in render_markdown(report)
    report["stages"]["ellipsoid"]["compile_seconds"] = 0.0
    assert "(incl. 0.5 s waiting for the background compile)" in render_markdown(report)
    report["stages"]["ellipsoid"]["compile_wait_seconds"] = 0.0
    assert "compile" not in render_markdown(report)


# --------------------------------------------- progress bars in a log (issue 24: "\r" x hundreds)
def test_a_simulation_bar_in_a_log_is_a_few_whole_lines(hand_controller, monkeypatch):
    import io
    import sys

    from f16.control.command import Doublet
    from f16.sim.simulate import SimulationSettings, simulate

    log = io.StringIO()
    monkeypatch.setattr(sys, "stderr", log)
    flight = SimulationSettings(
        dt=0.01, doublet=Doublet(amplitude_deg=2.0, start=1.0, width=3.0, duration=8.0))
    res = simulate(hand_controller(), cmq=[0.0], settings=flight, progress=True)
    assert res.t.size > 700  # 800 integration steps, each a tqdm update
    text = log.getvalue()
    assert "\r" not in text and 1 <= len(text.splitlines()) <= 4
    assert "800/800" in text.splitlines()[-1]


# ------------------------------------------------ further hostile command lines: one line each
HOSTILE_ARGV = [
    (["reproduce", "--seed", "1e3"], "--seed"),
    (["reproduce", "--seed", "0x10"], "--seed"),
    (["reproduce", "--seed", "nan"], "--seed"),
    (["reproduce", "--seed"], "--seed"),
    (["reproduce", "--gamma-factor", "inf"], "--gamma-factor"),
    (["reproduce", "--gamma-factor", "1,2"], "--gamma-factor"),
    (["reproduce", "--gamma-factor", "1.2.3"], "--gamma-factor"),
    (["reproduce", "--gamma-factor"], "--gamma-factor"),
    (["reproduce", "--workers", "0x2"], "--workers"),
    (["reproduce", "--workers", "2e0"], "--workers"),
    (["reproduce", "--workers", ""], "--workers"),
    (["reproduce", "--scheduler", ""], "--scheduler"),
    (["reproduce", "--scheduler", "tcp://:8786"], "--scheduler"),
    (["reproduce", "--scheduler", "tcp://host:0"], "--scheduler"),
    (["reproduce", "--scheduler", "tcp://host:-1"], "--scheduler"),
    (["reproduce", "--scheduler", "tls://host:99999"], "--scheduler"),
    (["reproduce", "--scheduler", "tcp://host:8786/path"], "--scheduler"),
    (["reproduce", "--scheduler", "tcp://ho st:8786"], "--scheduler"),
    (["study", "--scheduler", "udp://host:8786"], "--scheduler"),
    (["study", "--coefficients", "cmq"], "unknown coefficient"),
    (["study", "--coefficients", "Cmq;Cm"], "--coefficients"),
    (["study", "--coefficients", "Cmq,Zzz"], "unknown coefficient"),
    (["study", "--coefficients"], "--coefficients"),
    (["study", "--workers", "-1"], "--workers"),
    (["reproduce", "--coefficients", "Cmq"], "unrecognized"),
    (["reproduce", "--quick=1"], "--quick"),
    (["reproduce", "--out"], "--out"),
    (["reproduce", "--out", "a\0b"], "--out"),
    (["study", "--out", "  "], "--out"),
]


@pytest.mark.parametrize(("argv", "word"), HOSTILE_ARGV,
                         ids=[" ".join(a).replace("\0", "NUL") for a, _ in HOSTILE_ARGV])
def test_hostile_command_lines_end_in_one_line_before_any_work(capsys, tmp_path, monkeypatch,
                                                               argv, word):
    monkeypatch.chdir(tmp_path)
    called = []
    monkeypatch.setattr(cli.paper_pipeline, "reproduce", lambda *a, **k: called.append(1))
    monkeypatch.setattr(cli.study_pipeline, "study", lambda *a, **k: called.append(1))
    status, stdout, err = run(capsys, *argv)
    assert status == cli.EXIT_USAGE and stdout == "" and called == []
    assert_one_line(err, word, "error")
    assert list(tmp_path.iterdir()) == []


def test_sigterm_is_an_interrupt_that_keeps_finished_stages(tmp_path):
    """``kill PID`` (SIGTERM) on a run with worker processes: the run ends as after Ctrl-C,
    with its one line and exit status 130, and its finished stages stay for --resume."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "f16", "reproduce", "--quick", "--workers", "2", "--no-progress",
         "--out", str(out)], stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    lines = []
    try:
        for line in proc.stderr:  # wait for a finished stage, then stop it in the next
            lines.append(line)
            if "stage nominal: done" in line:
                break
        time.sleep(1.0)
        proc.send_signal(signal.SIGTERM)
        _, rest = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == cli.EXIT_INTERRUPTED, "".join(lines) + rest
    assert "interrupted; finished stages are saved" in rest
    assert (out / "stages" / "nominal.npz").is_file()
