"""MoveIt's attached collision objects (``robot_state.attached_collision_objects``) as carried
objects, their mass beside the scene in the problem file; written back by ``growpath export
--scene``; the round trip (import, solve, export, import again) gives the same problem."""

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from growpath.planner import SearchResult, score, solve_seed
from growpath.problem import ProblemError, load_problem, problem_from_dict
from growpath.results import search_to_dict

from panda_problem import panda_problem
import test_attached_collision as carry

SCENE = textwrap.dedent("""\
    name: bar under the hand
    robot_state:
      attached_collision_objects:
        - link_name: panda_hand
          object:
            header: {frame_id: panda_hand}
            id: part
            primitives: [{type: box, dimensions: [0.05, 0.05, 0.12]}]
            primitive_poses: [{position: [0.0, 0.0, 0.16], orientation: [0.0, 0.0, 0.0, 1.0]}]
          touch_links: [panda_leftfinger, panda_rightfinger]
    world:
      collision_objects:
        - header: {frame_id: panda_link0}
          id: bar
          primitives: [{type: box, dimensions: [0.35, 0.02, 0.02]}]
          primitive_poses: [{position: [0.475, 0.0, 0.07], orientation: [0.0, 0.0, 0.0, 1.0]}]
    """)


def scene_problem(folder, scene_file="cell.scene.yaml", masses="{ part = 1.0 }"):
    path = folder / "carry.toml"
    path.write_text(panda_problem(carry.ROBOT) + carry.CONSTRAINTS
                    + f'[scene]\nmoveit = "{scene_file}"\nattached_mass = {masses}\n')
    return path


def same_objects(a, b):
    assert [(o.name, o.frame, o.mass, o.touch_links) for o in a] == [(o.name, o.frame, o.mass, o.touch_links) for o in b]
    for x, y in zip(a, b):
        assert np.allclose(x.com, y.com, atol=1e-12) and np.allclose(x.inertia, y.inertia, rtol=1e-12, atol=1e-15)
        for s, t in zip(x.shapes, y.shapes, strict=True):
            assert s.kind == t.kind and np.allclose(s.pose, t.pose, atol=1e-12) and np.allclose(s.base_vertices, t.base_vertices, atol=1e-12)


def test_a_scenes_attached_object_is_carried_and_round_trips_through_export(tmp_path):
    (tmp_path / "cell.scene.yaml").write_text(SCENE)
    problem = load_problem(scene_problem(tmp_path))
    # The same object as written in the problem file itself (tests/test_attached_collision.py).
    written = carry.problem(carry.PART, carry.BAR)
    same_objects(problem.attached, written.attached)
    assert [o.name for o in problem.obstacles] == ["bar"]
    path = solve_seed(problem)
    assert path.converged and path.certificate["certified"] and path.certified_clearance >= carry.MARGIN - 1e-4
    results = tmp_path / "results.json"
    results.write_text(json.dumps(search_to_dict(SearchResult(problem, "fast", (path,), 0, 0.0))))
    out = tmp_path / "again"
    out.mkdir()
    run = subprocess.run([sys.executable, "-m", "growpath.cli", "export", str(results), "--scene", str(out / "cell.scene.yaml")],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    import yaml

    document = yaml.safe_load((out / "cell.scene.yaml").read_text())
    (message,) = document["robot_state"]["attached_collision_objects"]
    assert message["link_name"] == "panda_hand" and message["object"]["id"] == "part"
    assert message["touch_links"] == ["panda_leftfinger", "panda_rightfinger"]
    assert message["object"]["primitives"] == [{"type": "box", "dimensions": [0.05, 0.05, 0.12]}]
    again = load_problem(scene_problem(out))
    same_objects(again.attached, problem.attached)
    assert [(o.name, o.kind) for o in again.obstacles] == [(o.name, o.kind) for o in problem.obstacles]
    assert np.allclose(again.obstacles[0].base_vertices, problem.obstacles[0].base_vertices, atol=1e-12)
    # The same problem: the solved path costs the same under it.
    assert score(again, path).J_d == pytest.approx(path.J_d, rel=1e-12)


@pytest.mark.parametrize("masses,edit,field,fragment", [
    ("{}", None, "scene.attached_mass", "no mass for the scene's attached object 'part'"),
    ("{ part = 1.0, tool = 0.5 }", None, "scene.attached_mass.tool", "names no attached object"),
    ("{ part = -1.0 }", None, "scene.moveit attached object 'part'.mass", "non-negative"),
    ("{ part = 1.0 }", ("link_name: panda_hand", "link_name: panda_palm"), "scene.moveit", "link_name"),
    ("{ part = 1.0 }", ("header: {frame_id: panda_hand}", "header: {frame_id: world}"), "scene.moveit", "frame_id"),
])
def test_bad_attached_objects_of_a_scene_are_refused_in_one_line(tmp_path, masses, edit, field, fragment):
    (tmp_path / "cell.scene.yaml").write_text(SCENE if edit is None else SCENE.replace(*edit))
    with pytest.raises(ProblemError) as err:
        load_problem(scene_problem(tmp_path, masses=masses))
    assert err.value.field == field and fragment in str(err.value) and "\n" not in str(err.value), str(err.value)
