"""The run as MCAP: read back with the mcap reader, every topic's message count and the
poses, commands, laws and shape errors equal the run's arrays."""

import json
import math

import numpy as np
from mcap.reader import make_reader

from formation.control.model.modes import Mode
from formation.scenarios import load_scenario
from formation.scenarios.cli import main
from formation.scenarios.report.foxglove import SCHEMAS, scene_samples


def _read(path):
    topics: dict[str, list] = {}
    schemas: dict[str, str] = {}
    with path.open("rb") as stream:
        reader = make_reader(stream)
        for schema, channel, message in reader.iter_messages():
            schemas[channel.topic] = schema.name
            assert channel.message_encoding == "json" and schema.encoding == "jsonschema"
            topics.setdefault(channel.topic, []).append(
                (message.log_time, json.loads(message.data))
            )
    return topics, schemas


def test_a_run_as_mcap_matches_its_arrays(tmp_path):
    out = tmp_path / "out"
    assert main(["run", "obstacle_optimal", "--out", str(out), "--no-plots", "--mcap"]) == 0
    topics, schemas = _read(out / "run.mcap")
    with np.load(out / "trajectory.npz") as arrays:
        t, pose, control = arrays["t"], arrays["pose"], arrays["control"]
        mode, error, names = arrays["mode"], arrays["shape_error"], list(arrays["names"])
    assert set(schemas.values()) <= set(SCHEMAS)
    assert schemas["/scene/world"] == "foxglove.SceneUpdate"
    (world,) = topics["/scene/world"]
    ids = [e["id"] for e in world[1]["entities"]]
    scenario = load_scenario("obstacle_optimal")
    assert ids == [f"obstacle {k}" for k in range(len(scenario.obstacles))] + ["planned path"]
    scene = topics["/scene/robots"]
    assert len(scene) == len(scene_samples(t)) and len(scene) < len(t)
    assert [e["id"] for e in scene[0][1]["entities"]] == names
    radius = scene[0][1]["entities"][0]["cylinders"][0]["size"]["x"] / 2
    assert radius == scenario.robot.radius
    for r, name in enumerate(names):
        poses = topics[f"/robots/{name}/pose"]
        states = topics[f"/robots/{name}/state"]
        assert schemas[f"/robots/{name}/pose"] == "foxglove.PoseInFrame"
        assert len(poses) == len(states) == len(t)
        assert [stamp for stamp, _ in poses] == [round(s * 1e9) for s in t]
        xy = np.array([[m["pose"]["position"]["x"], m["pose"]["position"]["y"]] for _, m in poses])
        quaternion = np.array([[m["pose"]["orientation"][k] for k in "zw"] for _, m in poses])
        heading = 2 * np.arctan2(quaternion[:, 0], quaternion[:, 1])
        np.testing.assert_array_equal(xy, pose[:, r, :2])
        wrapped = np.angle(np.exp(1j * (heading - pose[:, r, 2])))
        assert np.abs(wrapped).max() < 1e-12
        commands = np.array([[m["v"], m["w"]] for _, m in states])
        np.testing.assert_array_equal(commands, control[:, r])
        assert [m["mode"] for _, m in states] == list(mode[:, r])
        assert {m["law"] for _, m in states} == {Mode(c).label for c in set(mode[:, r])}
        if r > 0:
            shape = np.array([m["shape_error"] for _, m in states])
            np.testing.assert_array_equal(shape, error[:, r - 1])
        else:
            assert all(m["shape_error"] is None for _, m in states)
    seconds = poses[-1][1]["timestamp"]
    assert math.isclose(seconds["sec"] + seconds["nsec"] / 1e9, t[-1])
