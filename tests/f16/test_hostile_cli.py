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
