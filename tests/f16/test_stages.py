"""The reproduction's stage store: atomic writes, config-keyed reuse, nothing saved on Ctrl-C."""

import numpy as np
import pytest

from f16.reproduce import Context, ReproduceConfig
from f16.stages import StageStore


def test_round_trip_with_nested_arrays(tmp_path):
    store = StageStore(tmp_path, {"a": 1}, resume=True)
    data = {"x": np.arange(3.0), "nested": {"M": np.eye(2), "s": "text", "v": 1.5}, "l": [1, 2]}
    store.save("stage", data)
    back = store.load("stage")
    np.testing.assert_array_equal(back["x"], data["x"])
    np.testing.assert_array_equal(back["nested"]["M"], np.eye(2))
    assert back["nested"]["s"] == "text" and back["l"] == [1, 2]
    assert not list(tmp_path.glob("stages/.*tmp*"))  # no temporary file left behind


def test_other_config_or_no_resume_is_not_reused(tmp_path):
    StageStore(tmp_path, {"a": 1}, resume=True).save("stage", {"v": 1})
    assert StageStore(tmp_path, {"a": 2}, resume=True).load("stage") is None
    assert StageStore(tmp_path, {"a": 1}, resume=False).load("stage") is None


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
