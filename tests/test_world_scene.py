import pytest

from arlight.world.builtin_scenes import BUILTIN, builtin_scene, open_scene
from arlight.world.mitsuba_scene import MitsubaSceneBuilder
from arlight.world.scene import SceneError, load_scene, parse_scene, scene_to_toml
from conftest import require_scene_data
from world_fixtures import box_room


@pytest.mark.parametrize("name", BUILTIN)
def test_builtin_scenes_load_build_and_round_trip(name, tmp_path):
    require_scene_data(name)
    scene, base = builtin_scene(name)
    assert scene.virtual_objects and scene.emitters
    path = tmp_path / f"{name}.toml"
    path.write_text(scene_to_toml(scene))
    again, _ = load_scene(path)
    assert again == scene
    mitsuba_scene = MitsubaSceneBuilder(scene, base).build("real+virtual")
    assert len(mitsuba_scene.emitters()) >= 2


def test_cornell_matches_the_thesis_description():
    scene, _ = builtin_scene("cornell")
    assert scene.emitter("ceiling_light").radiance == (15.0, 15.0, 15.0)
    assert scene.emitter("window").radiance == (3.0, 3.0, 3.0)
    assert any(s.name == "board" for s in scene.shapes)
    red = scene.materials["red"].albedo
    assert red[0] > 5 * red[1]  # strongly coloured: it bleeds


def test_errors_name_the_file_and_key(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nroom_min = [0, 0, 0]\nroom_max = [1, 1, 1]\n[view]\nposition = [0, 0, 0]\n'
                   'look_at = [1, 0, 0]\n[materials.a]\nalbedo = [0.5, 0.5]\n[[shapes]]\nname = "f"\n'
                   'kind = "rectangle"\nmaterial = "a"\nsize = [1, 1]\n')
    with pytest.raises(SceneError, match=r"bad.toml: materials\.a\.albedo"):
        load_scene(bad)
    with pytest.raises(SceneError, match="unknown material 'nope'"):
        box_room(extra_shapes=[{"name": "b", "kind": "box", "material": "nope", "size": (1, 1, 1)}])
    with pytest.raises(SceneError, match="size"):
        box_room(extra_shapes=[{"name": "b", "kind": "box", "material": "white", "size": (1, 1)}])
    with pytest.raises(SceneError, match="not a rectangle"):
        box_room(emitters=[{"name": "w", "kind": "window", "wall": "nowhere", "center": (0, 1, 1), "size": (1, 1)}])
    with pytest.raises(SceneError, match="no built-in scene"):
        open_scene("kitchen")
    with pytest.raises(SceneError, match="no such scene file"):
        open_scene(tmp_path / "missing.toml")
    with pytest.raises(SceneError, match="colour: Extra inputs"):
        parse_scene({**box_room().model_dump(), "colour": 1})
