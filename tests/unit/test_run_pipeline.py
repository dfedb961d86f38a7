"""Pipeline files: stage order derived from what the stages declare they read and write, configuration
resolved and checked, fingerprints that change exactly with what a stage's artifacts depend on."""

from __future__ import annotations

from pathlib import Path

import pytest

from pipelines.errors import ConfigError
from pipelines.floorplan.floorplan_config import CONFIG as FLOORPLAN_CONFIG
from pipelines.io.inputs import SCAN, in_scan
from pipelines.io.stage import SilentProgress
from pipelines.runner.order import Entry, dependency_order, predecessors
from pipelines.runner.pipeline_file import load_pipeline
from pipelines.runner.registry import STAGES
from semmap_cli.run_cmd import stage_lines


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "pipeline.toml"
    path.write_text(text)
    return path


def test_registry_inputs_have_producers_and_form_no_cycle(tmp_path: Path) -> None:
    written = {kind for stage in STAGES.values() for kind in stage.outputs}
    for stage in STAGES.values():
        for inp in stage.inputs:  # every kind read is written by a stage or lives in the scan
            assert in_scan(inp.kind) or inp.kind in written, (stage.name, inp.kind)
            assert inp.fallback is None or in_scan(inp.fallback) or inp.fallback in written
        assert set(stage.required) <= set(stage.options) and set(stage.paths) <= set(stage.options)
        # a stage writing only into the working scan has no folder; one writing a kind of its own does
        assert (stage.folder is None) == (bool(stage.outputs) and all(in_scan(k) for k in stage.outputs)
                                          and SCAN not in stage.outputs), stage.name  # fmt: skip
    names = [n for n in reversed(STAGES) if n != "import"]  # import needs a dataset option
    entries = [Entry(n, STAGES[n]) for n in names]
    order = dependency_order(entries, Path("x"))
    for i, entry in enumerate(order):
        assert predecessors(entry, entries) <= {e.name for e in order[:i]}, entry.name


def test_every_stage_and_evaluation_module_is_registered() -> None:
    assert set(STAGES) == {
        "import", "detect", "refine-detections", "refine-poses", "floorplan", "objects", "places",
        "plan-views", "places-simulate", "build-map", "localize", "eval-floorplan", "eval-detections",
        "eval-objects", "eval-places", "eval-localize",
    }  # fmt: skip


def _entries(names: list[str]) -> list[Entry]:
    return [Entry(n, STAGES[n]) for n in names]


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
        (
            ["objects", "refine-poses", "import", "detect"],
            {"refine-poses": {"import"}, "detect": {"import", "refine-poses"},
             "objects": {"import", "refine-poses", "detect"}},
        ),
        (
            ["localize", "build-map", "floorplan", "eval-localize", "places", "objects", "plan-views"],
            {"build-map": {"floorplan"}, "localize": {"build-map"}, "eval-localize": {"localize"},
             "places": {"objects", "floorplan"}, "plan-views": {"floorplan", "places"}},
        ),
    ],
)  # fmt: skip
def test_what_a_stage_reads_comes_from_the_pipeline_stages_writing_it(
    stages: list[str], edges: dict[str, set[str]]
) -> None:
    entries = _entries(stages)
    for entry in entries:
        if entry.name in edges:
            assert predecessors(entry, entries) == edges[entry.name], entry.name


def test_refined_detections_reach_objects_and_floorplan_only_when_refine_is_in_the_pipeline(
    tmp_path: Path,
) -> None:
    refined = {
        s.name: s for s in load_pipeline(write(tmp_path, 'stages = ["objects", "refine-detections"]')).stages
    }
    assert refined["objects"].sources == {"detections": "refine-detections", "scan": None}
    raw = {s.name: s for s in load_pipeline(write(tmp_path, 'stages = ["objects", "floorplan"]')).stages}
    assert raw["objects"].sources == {"floorplan": "floorplan", "scan": None}


def test_the_working_scan_is_the_latest_scan_output(tmp_path: Path) -> None:
    text = 'stages = ["floorplan", "refine-poses", "import"]\n[import]\nformat = "tum"\n'
    stages = {s.name: s for s in load_pipeline(write(tmp_path, text)).stages}
    assert list(stages) == ["import", "refine-poses", "floorplan"]
    assert stages["refine-poses"].sources["scan"] == "import"
    assert stages["floorplan"].sources["scan"] == "refine-poses"
    ctx = load_pipeline(write(tmp_path, text)).context(
        stages["floorplan"], Path("/src"), Path("/out"), SilentProgress(), False, False
    )
    assert ctx.scan_root == Path("/out/poses") and ctx.root == Path("/out")


def test_a_stage_runs_twice_under_entries_of_its_own(tmp_path: Path) -> None:
    text = (
        'stages = ["objects", "objects-voxels", "eval-objects", "eval-objects-voxels", "places"]\n'
        '[objects-voxels]\nstage = "objects"\nbackend = "voxels"\n'
        '[eval-objects-voxels]\nstage = "eval-objects"\nobjects = "objects-voxels"\n'
    )
    pipeline = load_pipeline(write(tmp_path, text))
    stages = {s.name: s for s in pipeline.stages}
    assert stages["objects-voxels"].config["backend"] == "voxels"
    assert stages["objects"].config["backend"] == "boxes"
    assert (stages["objects-voxels"].root, stages["objects-voxels"].folder) == (
        "objects-voxels",
        "objects-voxels/objects",
    )
    assert stages["eval-objects-voxels"].folder == "eval/objects-voxels"
    assert stages["eval-objects-voxels"].sources["objects"] == "objects-voxels"
    assert stages["eval-objects"].sources["objects"] == "objects"  # a further entry only where picked
    ctx = pipeline.context(
        stages["eval-objects-voxels"], Path("/s"), Path("/o"), SilentProgress(), False, False
    )
    assert ctx.upstream("objects") == Path("/o/objects-voxels/objects")
    assert stages["places"].sources["objects"] == "objects"


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ('stages = ["x"]\n[x]\nstage = "nope"\n', "unknown stage 'nope'"),
        ('stages = ["floorplan"]\n[floorplan]\nstage = "objects"\n', "needs a name of its own"),
        ('stages = ["poses"]\n[poses]\nstage = "refine-poses"\n', "needs a name of its own"),
        ('stages = ["eval-objects"]\n[eval-objects]\nobjects = "objects"\n', "must name another entry"),
        ('stages = ["refine-poses", "p2"]\n[p2]\nstage = "refine-poses"\n', "depend on each other"),
    ],
)
def test_wrong_entries_are_one_error(tmp_path: Path, text: str, problem: str) -> None:
    with pytest.raises(ConfigError, match=problem):
        load_pipeline(write(tmp_path, text))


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


def test_docs_list_every_stage_as_its_declarations_say() -> None:
    """docs/batch.md's stage block is `semmap run --list`, and its options table names each stage's own
    options: both follow the declarations."""
    text = (Path(__file__).resolve().parents[2] / "docs" / "batch.md").read_text()
    block = text.split("<!-- semmap run --list -->\n```text\n")[1].split("```\n<!-- end -->")[0]
    assert block.splitlines() == stage_lines()
    rows = {line.split("|")[1].strip(" `"): line for line in text.splitlines() if line.startswith("| `")}
    for stage in STAGES.values():
        row = rows["eval-*" if stage.report else stage.name] if stage.options else ""
        assert all(f"`{o}`" in row for o in stage.options), stage.name
