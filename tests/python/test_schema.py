"""scene.schema.json (the output of `rangesim schema`) read by a real JSON Schema validator: it
is a valid draft-07 schema, every shipped scene file passes it, and scenes the parser refuses
for an unknown key, a wrong type or a value out of range fail it, naming the key."""

import tomllib
from pathlib import Path

import pytest
from jsonschema import Draft7Validator

ROOT = Path(__file__).resolve().parents[2]
SCHEMA = __import__("json").loads((ROOT / "scene.schema.json").read_text())
VALIDATOR = Draft7Validator(SCHEMA)

SHIPPED = sorted(ROOT.glob("scenes/*.toml")) + [ROOT / "tests/slurm/scene.toml"]

MESH = '[[mesh]]\npath = "plane.obj"\n'
CAMERA = '[[sensor]]\nname = "cam"\nkind = "camera"\nwidth = 8\nheight = 6\n'


def errors(text):
    return list(VALIDATOR.iter_errors(tomllib.loads(text)))


def test_the_schema_is_a_valid_draft7_schema():
    Draft7Validator.check_schema(SCHEMA)


@pytest.mark.parametrize("scene", SHIPPED, ids=lambda p: p.name)
def test_shipped_scenes_pass(scene):
    found = list(VALIDATOR.iter_errors(tomllib.loads(scene.read_text())))
    assert not found, [f"{'/'.join(map(str, e.absolute_path))}: {e.message}" for e in found]


def test_a_minimal_scene_passes():
    assert errors(MESH + CAMERA) == []


# Each bad scene and a key the validator's error must name. All of them are also refused by the
# parser (tests/bad_input.rs has the same cases).
BAD = {
    "unknown top-level key": ('colour = "red"\n' + MESH + CAMERA, "colour"),
    "unknown mesh key": (MESH + "sclae = 2.0\n" + CAMERA, "sclae"),
    "mesh without a path": ("[[mesh]]\nscale = 2.0\n" + CAMERA, "path"),
    "mesh scale zero": (MESH + "scale = 0\n" + CAMERA, "scale"),
    "mesh up axis": (MESH + 'up = "x"\n' + CAMERA, "up"),
    "unknown sensor key": (MESH + CAMERA + "widht = 64\n", "widht"),
    "unknown sensor kind": (MESH + '[[sensor]]\nkind = "radar"\n', "kind"),
    "sensor without a kind": (MESH + '[[sensor]]\nname = "x"\n', "kind"),
    "width is a string": (MESH + '[[sensor]]\nkind = "camera"\nwidth = "big"\n', "width"),
    "width zero": (MESH + '[[sensor]]\nkind = "camera"\nwidth = 0\n', "width"),
    "hfov 180": (MESH + '[[sensor]]\nkind = "camera"\nhfov_deg = 180\n', "hfov_deg"),
    "translation of two": (MESH + CAMERA + "translation = [1, 2]\n", "translation"),
    "a key of another kind": (MESH + CAMERA + "subrays = 4\n", "subrays"),
    "material reflectivity above one": (MESH + CAMERA + '[material."Glass"]\nreflectivity = 1.5\n', "reflectivity"),
    "material texture unknown": (MESH + CAMERA + '[material."Wall"]\ntexture = "wood"\n', "texture"),
    "trajectory rate zero": (MESH + CAMERA + "[trajectory]\nrate_hz = 0\n", "rate_hz"),
    "keyframe without a time": (MESH + CAMERA + "[[trajectory.keyframe]]\ntranslation = [0, 0, 0]\n", "t"),
    "frames zero": (MESH + CAMERA + "[run]\nframes = 0\n", "frames"),
    "lidar ranging unknown": (MESH + '[[sensor]]\nkind = "lidar"\nranging = "sonic"\n', "ranging"),
    "lidar subrays 33": (MESH + '[[sensor]]\nkind = "lidar"\nsubrays = 33\n', "subrays"),
}


def named(err, key):
    """Whether `err` (or an error under it) is about `key`."""
    stack = [err]
    while stack:
        e = stack.pop()
        if key in map(str, e.absolute_path) or f"'{key}'" in e.message:
            return True
        stack.extend(e.context or [])
    return False


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scenes_fail_naming_the_key(case):
    text, key = BAD[case]
    found = errors(text)
    assert found, f"{case}: the schema accepts\n{text}"
    assert any(named(e, key) for e in found), f"{case}: no error names {key!r}: {[e.message for e in found]}"


def test_the_readme_example_passes():
    text = (ROOT / "README.md").read_text()
    block = text.split("## Scene files", 1)[1].split("```toml\n", 1)[1].split("```", 1)[0]
    found = errors(block)
    assert not found, [f"{'/'.join(map(str, e.absolute_path))}: {e.message}" for e in found]
