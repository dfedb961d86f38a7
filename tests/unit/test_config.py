"""Stage configuration: layers default → preset → TOML file → --set → typed values, unknown keys, type
checks, values."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from pipelines.errors import ConfigError
from pipelines.io.config import (
    AT_LEAST_ONE,
    NON_NEGATIVE,
    POSITIVE,
    SHARE,
    Param,
    Range,
    describe,
    parse_value,
    resolve_config,
)

SPEC = {
    "voxel_m": Param(0.05, "voxel size"),
    "iterations": Param(10, "solver iterations"),
    "refine": Param(True, "refine planes"),
    "name": Param("walls", "output name"),
    "thresholds": Param([0.25, 0.5], "IoU thresholds"),
    "backend": Param("boxes", "object backend", choices=("boxes", "voxels")),
    "seed": Param(None, "random seed (None: random)"),
    "camera.fx": Param(525.0, "focal length"),
}
PRESETS = {"fast": {"voxel_m": 0.1, "iterations": 3}, "fine": {"voxel_m": 0.02}}
VALID_KEYS = "backend, camera.fx, iterations, name, refine, seed, thresholds, voxel_m"


def _toml(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "stage.toml"
    path.write_text(text)
    return path


def test_defaults() -> None:
    assert resolve_config(SPEC) == {k: p.default for k, p in SPEC.items()}


def test_each_layer_overrides_the_previous(tmp_path: Path) -> None:
    file = _toml(tmp_path, "iterations = 5\nname = 'from-file'\n[camera]\nfx = 500\n")
    config = resolve_config(SPEC, PRESETS, "fast", file, ["name=from-set", "refine=false"])
    assert config["voxel_m"] == 0.1  # preset over default
    assert config["iterations"] == 5  # file over preset
    assert config["name"] == "from-set"  # --set over file
    assert config["refine"] is False
    assert config["camera.fx"] == 500.0 and isinstance(
        config["camera.fx"], float
    )  # nested table, int → float
    assert config["thresholds"] == [0.25, 0.5]  # untouched default


def test_preset_alone() -> None:
    assert resolve_config(SPEC, PRESETS, "fine")["voxel_m"] == 0.02
    assert resolve_config(SPEC, PRESETS, "fine")["iterations"] == 10


def test_later_set_wins() -> None:
    assert resolve_config(SPEC, overrides=["iterations=2", " iterations = 4 "])["iterations"] == 4


def test_unknown_preset_lists_the_presets() -> None:
    with pytest.raises(ConfigError) as err:
        resolve_config(SPEC, PRESETS, "turbo")
    assert str(err.value) == "--preset: unknown preset 'turbo' (valid presets: fast, fine)"


@pytest.mark.parametrize("layer", ["preset", "file", "set"])
def test_unknown_key_names_its_source_and_lists_valid_keys(layer: str, tmp_path: Path) -> None:
    file = _toml(tmp_path, "voxl_m = 0.1\n")
    kwargs: dict[str, Any] = {
        "preset": {"presets": {"bad": {"voxl_m": 0.1}}, "preset": "bad"},
        "file": {"config_file": file},
        "set": {"overrides": ["voxl_m=0.1"]},
    }[layer]
    source = {"preset": "preset 'bad'", "file": str(file), "set": "--set"}[layer]
    with pytest.raises(ConfigError) as err:
        resolve_config(SPEC, **kwargs)
    assert str(err.value) == f"{source}: unknown key 'voxl_m' (valid keys: {VALID_KEYS})"
    assert err.value.exit_code == 2


def test_nested_table_key_must_exist(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"unknown key 'camera.fy'"):
        resolve_config(SPEC, config_file=_toml(tmp_path, "[camera]\nfy = 1.0\n"))


@pytest.mark.parametrize(
    ("item", "value"),
    [
        ("iterations=3.0", 3),  # integral float → int
        ("voxel_m=1", 1.0),  # int → float
        ("thresholds=[0.1]", [0.1]),
        ("backend=voxels", "voxels"),
        ("seed=7", 7),  # None default: anything
        ("name='two words'", "two words"),
    ],
)
def test_accepted_values(item: str, value: Any) -> None:
    key = item.split("=")[0]
    got = resolve_config(SPEC, overrides=[item])[key]
    assert got == value and type(got) is type(value)


@pytest.mark.parametrize(
    ("item", "message"),
    [
        ("iterations=3.5", "iterations must be an integer, got 3.5"),
        ("iterations=true", "iterations must be an integer, got True"),
        ("voxel_m=small", "voxel_m must be a number, got 'small'"),
        ("refine=1", "refine must be true or false, got 1"),
        ("name=3", "name must be a string, got 3"),
        ("thresholds=0.5", "thresholds must be a list, got 0.5"),
        ("backend=mesh", "backend must be one of 'boxes', 'voxels', got 'mesh'"),
    ],
)
def test_wrong_types_are_errors(item: str, message: str) -> None:
    with pytest.raises(ConfigError) as err:
        resolve_config(SPEC, overrides=[item])
    assert str(err.value) == f"--set: {message}"


@pytest.mark.parametrize("item", ["iterations", "=3", "  =3"])
def test_set_needs_key_and_value(item: str) -> None:
    with pytest.raises(ConfigError, match=r"^--set: expected key=value"):
        resolve_config(SPEC, overrides=[item])


def test_config_file_problems_name_the_file(tmp_path: Path) -> None:
    missing = tmp_path / "absent.toml"
    with pytest.raises(ConfigError) as err:
        resolve_config(SPEC, config_file=missing)
    assert str(err.value) == f"{missing}: missing"
    bad = _toml(tmp_path, "voxel_m = = 1\n")
    with pytest.raises(ConfigError) as err:
        resolve_config(SPEC, config_file=bad)
    assert str(err.value).startswith(f"{bad}: not valid TOML (")
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(
    ("raw", "value"),
    [
        ("3", 3),
        ("-2.5", -2.5),
        ("1e-3", 0.001),
        ("true", True),
        ("false", False),
        ("[1, 2.5]", [1, 2.5]),
        ('"quoted"', "quoted"),
        ("plain words", "plain words"),
        ("out/kitchen.ply", "out/kitchen.ply"),
        ("", ""),
    ],
)
def test_parse_value(raw: str, value: Any) -> None:
    got = parse_value(raw)
    assert got == value and type(got) is type(value)


def test_describe_lists_every_key_with_default_and_doc() -> None:
    lines = describe(SPEC).splitlines()
    assert len(lines) == len(SPEC)
    assert lines[0] == "voxel_m = 0.05: voxel size"


RANGED = {
    "voxel_size": Param(0.05, "voxel size (m)", bounds=POSITIVE),
    "min_depth": Param(0.3, "nearest depth (m)", bounds=Range(0, 20)),
    "share": Param(0.5, "a share", bounds=SHARE),
    "count": Param(3, "a count", bounds=AT_LEAST_ONE),
    "iou": Param(0.5, "an IoU", bounds=Range(0, 1, lo_open=True)),
    "sigma": Param([0.02, 1.0], "[m, deg]", bounds=NON_NEGATIVE),
    "seed": Param(None, "random seed (None: random)", bounds=NON_NEGATIVE),
}


@pytest.mark.parametrize(
    ("item", "message"),
    [
        ("voxel_size=0", "voxel_size must be > 0 (got 0)"),
        ("voxel_size=-0.1", "voxel_size must be > 0 (got -0.1)"),
        ("voxel_size=nan", "voxel_size must be > 0 (got nan)"),
        ("min_depth=-1", "min_depth must be in [0, 20] (got -1)"),
        ("min_depth=20.5", "min_depth must be in [0, 20] (got 20.5)"),
        ("share=1.5", "share must be in [0, 1] (got 1.5)"),
        ("count=0", "count must be >= 1 (got 0)"),
        ("iou=0", "iou must be in (0, 1] (got 0)"),
        ("sigma=[0.02, -1]", "every value of sigma must be >= 0 (got [0.02, -1])"),
        ('sigma=["a"]', "sigma must hold numbers, got ['a']"),
    ],
)
def test_values_outside_the_range_are_errors(item: str, message: str) -> None:
    with pytest.raises(ConfigError) as err:
        resolve_config(RANGED, overrides=[item])
    assert str(err.value) == f"--set: {message}"


@pytest.mark.parametrize(
    "item", ["voxel_size=1e-6", "min_depth=0", "min_depth=20", "share=0", "share=1", "count=1", "iou=1"]
)
def test_bounds_are_inclusive_unless_open(item: str) -> None:
    key, value = item.split("=")
    assert resolve_config(RANGED, overrides=[item])[key] == float(value)


def test_ranges_are_checked_in_every_layer(tmp_path: Path) -> None:
    """A preset or a file out of range names itself, like --set; None (no value) is never checked."""
    with pytest.raises(ConfigError, match=r"^preset 'bad': count must be >= 1 \(got 0\)$"):
        resolve_config(RANGED, {"bad": {"count": 0}}, "bad")
    file = _toml(tmp_path, "share = 2\n")
    with pytest.raises(ConfigError, match=rf"^{file}: share must be in \[0, 1\] \(got 2\)$"):
        resolve_config(RANGED, config_file=file)
    assert resolve_config(RANGED)["seed"] is None


def test_describe_gives_the_range() -> None:
    assert describe(RANGED).splitlines()[0] == "voxel_size = 0.05 (> 0): voxel size (m)"


# --- typed values (flags, pipeline files): the same checks, no TOML round trip ---------------------------


def test_typed_values_win_over_set_and_keep_their_type(tmp_path: Path) -> None:
    file = _toml(tmp_path, "iterations = 5\n")
    values = {"iterations": 7, "camera.fx": 600, "name": 'a "quoted" name', "refine": None}
    config = resolve_config(SPEC, PRESETS, "fast", file, ["iterations=6", "refine=false"], values=values)
    assert config["iterations"] == 7  # the flag over --set over the file
    assert config["camera.fx"] == 600.0 and isinstance(config["camera.fx"], float)  # int → float
    assert config["name"] == 'a "quoted" name'  # a string is never parsed as TOML
    assert config["refine"] is False  # None: the flag was not given
    assert resolve_config(SPEC, values={"thresholds": (0.1, 0.9)})["thresholds"] == [0.1, 0.9]


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"count": 0}, "--count: count must be >= 1 (got 0)"),
        ({"voxel_size": float("inf"), "share": 2}, "--share: share must be in [0, 1] (got 2)"),
        ({"min_depth": "far"}, "--min-depth: min_depth must be a number, got 'far'"),
        ({"count": 2.5}, "--count: count must be an integer, got 2.5"),
        ({"sigma": [0.02, -1]}, "--sigma: every value of sigma must be >= 0 (got [0.02, -1])"),
        ({"nope": 1}, "--nope: unknown key 'nope' (valid keys: count, iou, min_depth, seed, share, sigma,"),
    ],
)
def test_a_bad_typed_value_names_its_flag(values: dict[str, Any], message: str) -> None:
    with pytest.raises(ConfigError) as err:
        resolve_config(RANGED, values=values)
    assert str(err.value).startswith(message)


def test_a_bad_typed_value_names_the_given_source() -> None:
    with pytest.raises(ConfigError) as err:
        resolve_config(SPEC, values={"backend": "octree"}, values_source="[objects]")
    assert str(err.value) == "[objects]: backend must be one of 'boxes', 'voxels', got 'octree'"
