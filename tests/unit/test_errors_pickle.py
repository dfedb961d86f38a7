"""semmap's errors survive pickling, so a worker process (process pools, dask) reports them intact."""

from __future__ import annotations

import pickle

from pipelines.errors import BadInputError, BrokenFrameError, ConfigError


def test_errors_cross_process_boundaries_intact() -> None:
    for err in (
        BadInputError("/x/scan.json", "missing"),
        BadInputError(None, "no file"),
        ConfigError("cfg.toml", "unknown key 'a'"),
        BrokenFrameError("/x/depth/1.png", "no valid pixel", 7),
    ):
        back = pickle.loads(pickle.dumps(err))
        assert type(back) is type(err) and str(back) == str(err)
        assert (back.path, back.problem, back.exit_code) == (err.path, err.problem, err.exit_code)
    assert pickle.loads(pickle.dumps(BrokenFrameError("/f.png", "bad", 3))).frame == 3
