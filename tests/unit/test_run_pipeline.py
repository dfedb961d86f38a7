"""Pipeline files: stage order derived from what the stages declare they read and write, configuration
resolved and checked, fingerprints that change exactly with what a stage's artifacts depend on."""

from __future__ import annotations

from pathlib import Path

import pytest

from pipelines.errors import ConfigError
from pipelines.floorplan.config import CONFIG as FLOORPLAN_CONFIG
from pipelines.io.inputs import in_scan
from pipelines.runner.order import dependency_order, predecessors
from pipelines.runner.pipeline_file import load_pipeline
from pipelines.runner.registry import STAGES


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "pipeline.toml"
    path.write_text(text)
    return path


def test_registry_inputs_have_producers_and_form_no_cycle() -> None:
    written = {kind for stage in STAGES.values() for kind in stage.outputs}
    for stage in STAGES.values():
        for inp in stage.inputs:  # every kind read is written by a stage or lives in the scan
            assert in_scan(inp.kind) or inp.kind in written, (stage.name, inp.kind)
            assert inp.fallback is None or in_scan(inp.fallback) or inp.fallback in written
        assert set(stage.required) <= set(stage.options) and set(stage.paths) <= set(stage.options)
        assert (stage.folder is None) == all(in_scan(k) for k in stage.outputs), stage.name
    names = list(reversed(STAGES))
    order = dependency_order(names, STAGES, Path("x"))
    for i, name in enumerate(order):
        assert predecessors(STAGES[name], names, STAGES) <= set(order[:i]), name


@pytest.mark.parametrize(
    ("stages", "edges"),
    [  # (stage, what it reads from): derived from the declared inputs
        (
            ["objects", "floorplan", "refine-detections", "detect"],
            {"refine-detections": {"detect"}, "floorplan": {"refine-detections"},
             "objects": {"refine-detections", "floorplan"}},
        ),
        (
            ["objects", "floorplan", "detect", "eval-detections"],
            {"floorplan": {"detect"}, "objects": {"detect", "floorplan"}, "eval-detections": {"detect"}},
        ),
        (["eval-detections", "refine-detections"], {"eval-detections": {"refine-detections"}}),
        (["objects", "import"], {"objects": {"import"}}),
    ],
)  # fmt: skip
def test_what_a_stage_reads_comes_from_the_pipeline_stages_writing_it(
    stages: list[str], edges: dict[str, set[str]]
) -> None:
    for name, before in edges.items():
        assert predecessors(STAGES[name], stages, STAGES) == before, name


def test_refined_detections_reach_objects_and_floorplan_only_when_refine_is_in_the_pipeline(
    tmp_path: Path,
) -> None:
    refined = load_pipeline(write(tmp_path, 'stages = ["objects", "refine-detections"]'))
    assert refined.folders == {"detections": "detections", "objects": "objects"}
    raw = load_pipeline(write(tmp_path, 'stages = ["objects", "floorplan"]'))
    assert "detections" not in raw.folders


def test_stages_run_in_dependency_order_whatever_the_file_order(tmp_path: Path) -> None:
    path = write(
        tmp_path, 'stages = ["eval-objects", "eval-floorplan", "objects", "floorplan", "refine-detections"]'
    )
    names = [s.name for s in load_pipeline(path).stages]
    assert names.index("floorplan") < names.index("objects") < names.index("eval-objects")
    assert names.index("floorplan") < names.index("eval-floorplan")
    assert sorted(names) == sorted(
        ["eval-objects", "eval-floorplan", "objects", "floorplan", "refine-detections"]
    )


def test_configuration_layers_apply_and_paths_resolve_from_the_file(tmp_path: Path) -> None:
    (tmp_path / "fp.toml").write_text("max_depth_m = 3.0\ninlier_m = 0.04\n")
    path = write(
        tmp_path,
        'stages = ["floorplan", "detect"]\n[floorplan]\nconfig = "fp.toml"\nset = { inlier_m = 0.07 }\n'
        '[detect]\nmodel = "models/m.onnx"\narch = "yolox"\n',
    )
    stages = {s.name: s for s in load_pipeline(path).stages}
    fp = stages["floorplan"].config
    assert fp["max_depth_m"] == 3.0 and fp["inlier_m"] == 0.07  # set wins over the file
    assert fp["sample_width"] == FLOORPLAN_CONFIG["sample_width"].default
    assert stages["detect"].options["model"] == str(tmp_path / "models" / "m.onnx")
    assert [s for s in stages] == ["detect", "floorplan"]


def test_set_values_keep_their_toml_type(tmp_path: Path) -> None:
    """`set` values reach the stage as TOML gave them: `inf` is a float (a JSON round trip once made it
    the string 'Infinity'), and a NaN is refused by the key's range, naming the section."""
    (stage,) = load_pipeline(
        write(tmp_path, 'stages = ["floorplan"]\n[floorplan]\nset = { max_depth_m = inf }\n')
    ).stages
    assert stage.config["max_depth_m"] == float("inf")
    with pytest.raises(ConfigError, match=r"\[floorplan\]: max_depth_m must be > 0 \(got nan\)$"):
        load_pipeline(write(tmp_path, 'stages = ["floorplan"]\n[floorplan]\nset = { max_depth_m = nan }\n'))


def test_objects_backend_selects_its_configuration(tmp_path: Path) -> None:
    path = write(tmp_path, 'stages = ["objects"]\n[objects]\nbackend = "boxes"\npreset = "naive"\n')
    (stage,) = load_pipeline(path).stages
    assert stage.config["backend"] == "boxes"


def test_fingerprints_follow_the_stages_each_one_depends_on(tmp_path: Path) -> None:
    base = 'stages = ["floorplan", "eval-floorplan", "refine-detections", "eval-detections"]\n'
    a = {s.name: s.fingerprint for s in load_pipeline(write(tmp_path, base)).stages}
    b = {
        s.name: s.fingerprint
        for s in load_pipeline(write(tmp_path, base + "[floorplan]\nset = { inlier_m = 0.07 }\n")).stages
    }
    assert a["floorplan"] != b["floorplan"] and a["eval-floorplan"] != b["eval-floorplan"]
    assert a["refine-detections"] == b["refine-detections"] and a["eval-detections"] == b["eval-detections"]


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ('stages = ["floorplan", "mapping"]', "unknown stage 'mapping' (valid stages: import,"),
        ('stages = ["eval-floorplan"]', "stage 'eval-floorplan' needs 'floorplan' in `stages`"),
        ('stages = ["eval-objects"]', "stage 'eval-objects' needs 'objects' in `stages` (it reads objects)"),
        ("stages = []", "`stages` must be a non-empty list"),
        ('stages = ["floorplan", "floorplan"]', "listed twice"),
        ('stages = ["floorplan"]\n[objects]\n', "unknown key or section 'objects'"),
        (
            'stages = ["floorplan"]\n[floorplan]\nsett = {}\n',
            "[floorplan]: unknown key 'sett' (valid keys: preset",
        ),
        (
            'stages = ["floorplan"]\n[floorplan]\nset = { nope = 1 }\n',
            "[floorplan]: unknown key 'nope' (valid keys:",
        ),
        ('stages = ["floorplan"]\n[floorplan]\nset = { inlier_m = "x" }\n', "inlier_m must be a number"),
        ('stages = ["floorplan"]\n[floorplan]\npreset = "fast-ish"\n', "unknown preset 'fast-ish'"),
        ('stages = ["detect"]\n[detect]\narch = "yolox"\n', "[detect]: `model` is required"),
        ('stages = ["floorplan"]\n[floorplan]\nconfig = "none.toml"\n', "none.toml: missing"),
        ("stages = [", "not valid TOML"),
    ],
)
def test_a_wrong_pipeline_file_is_one_error_naming_it(tmp_path: Path, text: str, problem: str) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        load_pipeline(path)
    assert str(err.value).startswith(f"{path}: ")
    assert problem in str(err.value)
