"""The run as an MCAP file that opens in Foxglove as it is: JSON messages under Foxglove's own
schema names, stamped in simulated time.

Topics (``NAME`` a robot's name):

- ``/robots/NAME/pose``: ``foxglove.PoseInFrame``, every sample: the robot's axle centre and
  heading in the ``world`` frame;
- ``/robots/NAME/state``: ``formation.RobotState``, every sample: its command ``v`` (m/s),
  ``w`` (rad/s), the law it runs (``mode``, ``law``) and, for a follower, its two shape errors
  (m, or m and rad);
- ``/scene/robots``: ``foxglove.SceneUpdate`` at 25 Hz of simulated time at most: a cylinder
  of the robot's radius and an arrow along its heading per robot;
- ``/scene/world``: ``foxglove.SceneUpdate`` once, at t = 0: the discs, the walls and the
  leader's planned path as a line.
"""

import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from mcap.writer import Writer

from formation.control.model.modes import Mode
from formation.scenarios.jobs.pipeline import RunResult
from formation.scenarios.plots.drawing import robot_colours

FRAME = "world"
SCENE_RATE_HZ = 25.0
HEIGHT = 0.2
"""m: how tall the robots and obstacles stand in the 3D panel."""


def _object(title: str, properties: dict[str, Any]) -> dict[str, Any]:
    return {"title": title, "type": "object", "properties": properties}


_NUMBER = {"type": "number"}
_TIME = _object("time", {"sec": {"type": "integer"}, "nsec": {"type": "integer"}})
_VECTOR = _object("foxglove.Vector3", {k: _NUMBER for k in "xyz"})
_POSE = _object(
    "foxglove.Pose",
    {
        "position": _VECTOR,
        "orientation": _object("foxglove.Quaternion", dict.fromkeys("xyzw", _NUMBER)),
    },
)
_COLOR = _object("foxglove.Color", dict.fromkeys("rgba", _NUMBER))
_LIST = {"type": "array"}
_ENTITY = _object(
    "foxglove.SceneEntity",
    {
        "timestamp": _TIME,
        "frame_id": {"type": "string"},
        "id": {"type": "string"},
        "lifetime": _TIME,
        "frame_locked": {"type": "boolean"},
        **{k: _LIST for k in ("metadata", "arrows", "cubes", "spheres", "cylinders", "lines")},
        **{k: _LIST for k in ("triangles", "texts", "models")},
    },
)
SCHEMAS: dict[str, dict[str, Any]] = {
    "foxglove.PoseInFrame": _object(
        "foxglove.PoseInFrame", {"timestamp": _TIME, "frame_id": {"type": "string"}, "pose": _POSE}
    ),
    "foxglove.SceneUpdate": _object(
        "foxglove.SceneUpdate",
        {"deletions": _LIST, "entities": {"type": "array", "items": _ENTITY}},
    ),
    "formation.RobotState": _object(
        "formation.RobotState",
        {
            "timestamp": _TIME,
            "v": _NUMBER,
            "w": _NUMBER,
            "mode": {"type": "integer"},
            "law": {"type": "string"},
            "shape_error": {"type": ["array", "null"], "items": _NUMBER},
        },
    ),
}


def _time(t: float) -> dict[str, int]:
    ns = round(t * 1e9)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _pose(x: float, y: float, z: float = 0.0, heading: float = 0.0) -> dict[str, Any]:
    half = heading / 2
    return {
        "position": {"x": x, "y": y, "z": z},
        "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(half), "w": math.cos(half)},
    }


def _color(hex_colour: str, alpha: float = 1.0) -> dict[str, float]:
    r, g, b = (int(hex_colour[i : i + 2], 16) / 255 for i in (1, 3, 5))
    return {"r": r, "g": g, "b": b, "a": alpha}


def _entity(t: float, name: str, **primitives: list[dict[str, Any]]) -> dict[str, Any]:
    entity: dict[str, Any] = {
        "timestamp": _time(t),
        "frame_id": FRAME,
        "id": name,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": False,
        "metadata": [],
    }
    for kind in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts"):
        entity[kind] = primitives.get(kind, [])
    entity["models"] = []
    return entity


def _world(result: RunResult) -> dict[str, Any]:
    scenario = result.scenario
    entities = []
    grey = {"r": 0.5, "g": 0.5, "b": 0.5, "a": 1.0}
    for k, disc in enumerate(scenario.obstacles):
        if disc.moving:
            continue  # on /scene/robots, where it is at each frame
        cylinder = {
            "pose": _pose(*disc.center, HEIGHT / 2),
            "size": {"x": 2 * disc.radius, "y": 2 * disc.radius, "z": HEIGHT},
            "bottom_scale": 1.0,
            "top_scale": 1.0,
            "color": grey,
        }
        entities.append(_entity(0.0, f"obstacle {k}", cylinders=[cylinder]))
    for k, wall in enumerate(scenario.walls):
        cube = {
            "pose": _pose(*wall.center, HEIGHT / 2, wall.angle),
            "size": {"x": wall.size[0], "y": wall.size[1], "z": HEIGHT},
            "color": grey,
        }
        entities.append(_entity(0.0, f"wall {k}", cubes=[cube]))
    if result.plan is not None:
        times = np.linspace(0.0, result.plan.duration, 20 * result.plan.intervals + 1)
        xy = result.plan.pose_at(times)[:, :2]
        line = {
            "type": 0,
            "pose": _pose(0.0, 0.0),
            "thickness": 0.03,
            "scale_invariant": False,
            "points": [{"x": float(x), "y": float(y), "z": 0.01} for x, y in xy],
            "color": _color("#111111"),
            "colors": [],
            "indices": [],
        }
        entities.append(_entity(0.0, "planned path", lines=[line]))
    return {"deletions": [], "entities": entities}


def _robots(result: RunResult, k: int, colours: list[str]) -> dict[str, Any]:
    trajectory, radius = result.trajectory, result.scenario.robot.radius
    t = float(trajectory.t[k])
    entities = []
    for r, name in enumerate(trajectory.names):
        x, y, heading = (float(v) for v in trajectory.pose[k, r])
        cylinder = {
            "pose": _pose(x, y, HEIGHT / 2, heading),
            "size": {"x": 2 * radius, "y": 2 * radius, "z": HEIGHT},
            "bottom_scale": 1.0,
            "top_scale": 1.0,
            "color": _color(colours[r], 0.8),
        }
        arrow = {
            "pose": _pose(x, y, HEIGHT + 0.01, heading),
            "shaft_length": 1.2 * radius,
            "shaft_diameter": 0.2 * radius,
            "head_length": 0.5 * radius,
            "head_diameter": 0.5 * radius,
            "color": _color("#000000"),
        }
        entities.append(_entity(t, name, cylinders=[cylinder], arrows=[arrow]))
    for i, disc in enumerate(result.scenario.obstacles):
        if disc.moving:
            x, y = (float(v) for v in disc.center_at(t))
            moving = {
                "pose": _pose(x, y, HEIGHT / 2),
                "size": {"x": 2 * disc.radius, "y": 2 * disc.radius, "z": HEIGHT},
                "bottom_scale": 1.0,
                "top_scale": 1.0,
                "color": {"r": 0.5, "g": 0.5, "b": 0.5, "a": 1.0},
            }
            entities.append(_entity(t, f"obstacle {i}", cylinders=[moving]))
    return {"deletions": [], "entities": entities}


def scene_samples(t: np.ndarray) -> range:
    """The samples ``/scene/robots`` is written at: at most SCENE_RATE_HZ of simulated time."""
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    return range(0, len(t), max(1, round(1.0 / (SCENE_RATE_HZ * dt))))


def _messages(result: RunResult) -> Iterator[tuple[str, float, dict[str, Any]]]:
    """``(topic, t, message)`` of the whole run, in time order."""
    trajectory = result.trajectory
    followers = {f.name: j for j, f in enumerate(result.scenario.formation.followers)}
    colours = robot_colours(len(trajectory.names))
    scene = set(scene_samples(trajectory.t))
    yield "/scene/world", 0.0, _world(result)
    for k, t in enumerate(trajectory.t):
        stamp = _time(float(t))
        for r, name in enumerate(trajectory.names):
            x, y, heading = (float(v) for v in trajectory.pose[k, r])
            yield (
                f"/robots/{name}/pose",
                float(t),
                {"timestamp": stamp, "frame_id": FRAME, "pose": _pose(x, y, 0.0, heading)},
            )
            mode = Mode(int(trajectory.mode[k, r]))
            j = followers.get(name)
            error = None if j is None else [float(e) for e in result.shape_error[k, j]]
            if error is not None and not all(map(math.isfinite, error)):
                error = None  # a removed follower has no shape
            yield (
                f"/robots/{name}/state",
                float(t),
                {
                    "timestamp": stamp,
                    "v": float(trajectory.control[k, r, 0]),
                    "w": float(trajectory.control[k, r, 1]),
                    "mode": int(mode),
                    "law": mode.label,
                    "shape_error": error,
                },
            )
        if k in scene:
            yield "/scene/robots", float(t), _robots(result, k, colours)


def _topic_schema(topic: str) -> str:
    if topic.endswith("/pose"):
        return "foxglove.PoseInFrame"
    if topic.endswith("/state"):
        return "formation.RobotState"
    return "foxglove.SceneUpdate"


def write_mcap(result: RunResult, path: Path) -> None:
    """Write ``result`` to ``path`` as MCAP (see the module's notes for the topics)."""
    with Path(path).open("wb") as stream:
        writer = Writer(stream)
        writer.start(profile="", library="formation")
        schema_ids = {
            name: writer.register_schema(name, "jsonschema", json.dumps(schema).encode())
            for name, schema in SCHEMAS.items()
        }
        channels: dict[str, int] = {}
        for topic, t, message in _messages(result):
            if topic not in channels:
                schema = schema_ids[_topic_schema(topic)]
                channels[topic] = writer.register_channel(topic, "json", schema)
            ns = round(t * 1e9)
            data = json.dumps(message, allow_nan=False, separators=(",", ":")).encode()
            writer.add_message(channels[topic], log_time=ns, data=data, publish_time=ns)
        writer.finish()
