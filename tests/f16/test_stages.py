"""The reproduction's stage store: atomic writes, config-keyed reuse, damaged files recomputed."""

import json
import zipfile
from dataclasses import dataclass

import numpy as np
import pytest

from f16.driver import ABSENT, Context, StageRecord
from f16.driver.store import (
    STORE_FORMAT,
    DamagedStageError,
    OlderStageError,
    StageStore,
    read_stage,
)
from f16.paper.config import ReproduceConfig


def _data():
    return {"x": np.arange(3.0), "nested": {"M": np.eye(2), "s": "text", "v": 1.5},
            "l": [1, 2], "flags": np.array([True, False]), "nan": float("nan")}


def test_round_trip_with_nested_arrays(tmp_path):
    store = StageStore(tmp_path, {"a": 1}, resume=True)
    data = _data()
    store.save("stage", data)
    back = store.load("stage")
    np.testing.assert_array_equal(back["x"], data["x"])
    np.testing.assert_array_equal(back["nested"]["M"], np.eye(2))
    np.testing.assert_array_equal(back["flags"], [True, False])
    assert back["nested"]["s"] == "text" and back["l"] == [1, 2] and np.isnan(back["nan"])
    assert not list(tmp_path.glob("stages/.*tmp*"))  # no temporary file left behind


def test_the_file_carries_its_format_and_a_checksum_per_array(tmp_path):
    store = StageStore(tmp_path, {"a": 1}, resume=True)
    store.save("stage", _data())
    with np.load(store.path("stage")) as npz:
        meta = json.loads(str(npz["__meta__"]))
    assert meta["__format__"] == STORE_FORMAT
    assert set(meta["__manifest__"]) == {"x", "nested.M", "flags"}
    assert all(len(h) == 64 for h in meta["__manifest__"].values())


def test_other_config_or_no_resume_is_not_reused(tmp_path):
    lines = []
    StageStore(tmp_path, {"a": 1}, resume=True).save("stage", {"v": 1})
    assert StageStore(tmp_path, {"a": 2}, resume=True, log=lines.append).load("stage") is None
    assert StageStore(tmp_path, {"a": 1}, resume=False).load("stage") is None
    assert len(lines) == 1 and "another configuration" in lines[0]


def _truncate(path):
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _garbage(path):
    path.write_bytes(b"not a stage file at all" * 20)


def _foreign_npz(path):
    np.savez(path, a=np.arange(4))  # a valid .npz of another program


def _other_store_format(path):
    with np.load(path) as npz:
        content = {k: npz[k] for k in npz.files}
    meta = json.loads(str(content["__meta__"]))
    meta["__format__"] = "f16.stages/1"
    content["__meta__"] = np.array(json.dumps(meta))
    np.savez(path, **content)


def _altered_array(path):
    """Same archive, one array's values changed but its manifest kept: the checksum catches it."""
    with np.load(path) as npz:
        content = {k: npz[k] for k in npz.files}
    content["x"] = content["x"] + 1.0
    np.savez_compressed(path, **content)


def _missing_array(path):
    with np.load(path) as npz:
        content = {k: npz[k] for k in npz.files if k != "nested.M"}
    np.savez(path, **content)


def _npy_file(path):
    with open(path, "wb") as fh:
        np.save(fh, np.arange(3))


def _directory(path):
    path.unlink()
    path.mkdir()


DAMAGE = [_truncate, _garbage, _foreign_npz, _altered_array, _missing_array, _npy_file,
          _directory]


@pytest.mark.parametrize("damage", DAMAGE, ids=lambda f: f.__name__.strip("_"))
def test_damaged_stage_is_named_set_aside_and_recomputed(tmp_path, damage):
    cfg = ReproduceConfig.make(quick=True)
    first = Context(cfg, StageStore(tmp_path, {"k": 0}, resume=True), tmp_path, progress=False,
                    verbose=False)
    original = _data()
    first.cached("stage", lambda: original)
    path = first.store.path("stage")
    damage(path)
    with pytest.raises(DamagedStageError):
        read_stage(path)
    lines, calls = [], []
    again = Context(cfg, StageStore(tmp_path, {"k": 0}, resume=True, log=lines.append), tmp_path,
                    progress=False)
    data = again.cached("stage", lambda: calls.append(1) or _data())
    assert calls == [1] and again.reused == []  # recomputed, not reused
    np.testing.assert_array_equal(data["x"], original["x"])
    assert path.is_file() and read_stage(path)[0]["nested"]["s"] == "text"  # saved afresh
    assert path.with_name("stage.npz.damaged").exists()  # the damaged file is kept aside
    damaged = [line for line in lines if "damaged" in line]
    assert len(damaged) == 1 and "\n" not in damaged[0] and str(path) in damaged[0]


def test_truncated_file_raises_badzipfile_without_the_store(tmp_path):
    """What --resume met before the manifest: the raw zipfile error the store now absorbs."""
    store = StageStore(tmp_path, {"k": 0}, resume=True)
    store.save("stage", _data())
    _truncate(store.path("stage"))
    with pytest.raises(zipfile.BadZipFile), np.load(store.path("stage")) as npz:
        npz["x"]


def test_stale_temporary_files_are_removed(tmp_path):
    (tmp_path / "stages").mkdir()
    stale = tmp_path / "stages" / ".stage.tmp.npz"
    stale.write_bytes(b"half")
    StageStore(tmp_path, {"k": 0}, resume=True)
    assert not stale.exists()


def test_interrupted_stage_is_not_saved_and_finished_ones_are_reused(tmp_path):
    cfg = ReproduceConfig.make(quick=True)
    ctx = Context(cfg, StageStore(tmp_path, {"k": 0}, resume=True), tmp_path, progress=False)
    assert ctx.cached("done", lambda: {"v": 42}) == {"v": 42}

    def interrupted():
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        ctx.cached("half", interrupted)
    assert not ctx.store.path("half").exists()
    calls = []
    again = Context(cfg, StageStore(tmp_path, {"k": 0}, resume=True), tmp_path, progress=False)
    assert again.cached("done", lambda: calls.append(1) or {"v": 0}) == {"v": 42}
    assert calls == [] and again.reused == ["done"]
    assert again.timings["done"] == ctx.timings["done"]


# --- versions: an older store or stage format, an older record ------------------------------

def test_an_older_store_format_is_recomputed_and_said_in_one_line(tmp_path):
    cfg = ReproduceConfig.make(quick=True)
    first = Context(cfg, StageStore(tmp_path, {"k": 0}, resume=True), tmp_path, progress=False,
                    verbose=False)
    for name in ("a", "b"):
        first.cached(name, _data)
        _other_store_format(first.store.path(name))  # written as f16.stages/1
    with pytest.raises(OlderStageError, match=r"store format f16\.stages/1"):
        read_stage(first.store.path("a"))
    lines, calls = [], []
    again = Context(cfg, StageStore(tmp_path, {"k": 0}, resume=True, log=lines.append),
                    tmp_path, progress=False, verbose=False)
    for name in ("a", "b"):
        again.cached(name, lambda: calls.append(1) or _data())
    assert calls == [1, 1] and again.reused == []
    assert len(lines) == 1 and "older version" in lines[0] and "f16.stages/1" in lines[0]
    assert not list(tmp_path.glob("stages/*.damaged"))  # not damaged: just old
    assert read_stage(first.store.path("a"))[0]["nested"]["s"] == "text"  # rewritten


def test_an_older_stage_format_is_recomputed_and_said_in_one_line(tmp_path):
    StageStore(tmp_path, {"k": 0, "stage_format": 6}, resume=True).save("stage", {"v": 1})
    lines = []
    store = StageStore(tmp_path, {"k": 0, "stage_format": 7}, resume=True, log=lines.append)
    assert store.load("stage") is None
    assert lines == [f"resume: stage stage and any other stage in {store.dir} stored by an "
                     "older version (stage format 6; this version writes 7) are recomputed"]
    # another setting is another configuration, not an older version
    assert StageStore(tmp_path, {"k": 1, "stage_format": 7}, resume=True,
                      log=lines.append).load("stage") is None
    assert "another configuration" in lines[-1]


@dataclass
class _Record(StageRecord):
    OPTIONAL = ("extra",)
    x: np.ndarray
    label: str
    extra: float = ABSENT


def test_a_record_round_trips_through_the_store(tmp_path):
    cfg = ReproduceConfig.make(quick=True)
    ctx = Context(cfg, StageStore(tmp_path, {"k": 0}, resume=True), tmp_path, progress=False,
                  verbose=False)
    made = ctx.cached("rec", lambda: _Record(np.arange(3.0), "a"), _Record)
    assert made.to_json().keys() == {"x", "label"} and not made.has("extra")
    again = Context(cfg, StageStore(tmp_path, {"k": 0}, resume=True), tmp_path, progress=False,
                    verbose=False)
    back = again.cached("rec", lambda: pytest.fail("recomputed"), _Record)
    assert isinstance(back, _Record) and back.label == "a" and back.extra is ABSENT
    np.testing.assert_array_equal(back.x, made.x)


def test_a_stored_stage_with_other_fields_is_an_older_record(tmp_path):
    cfg = ReproduceConfig.make(quick=True)
    ctx = Context(cfg, StageStore(tmp_path, {"k": 0}, resume=True), tmp_path, progress=False,
                  verbose=False)
    ctx.cached("rec", lambda: {"x": np.arange(3.0), "name": "renamed field"})
    with pytest.raises(OlderStageError, match=r"missing \['label'\]; unknown \['name'\]"):
        _Record.from_json({"x": 1, "name": "a"})
    lines = []
    again = Context(cfg, StageStore(tmp_path, {"k": 0}, resume=True, log=lines.append),
                    tmp_path, progress=False, verbose=False)
    rec = again.cached("rec", lambda: _Record(np.zeros(2), "new"), _Record)
    assert rec.label == "new" and again.reused == []
    assert len(lines) == 1 and "older version" in lines[0] and "_Record fields" in lines[0]
