"""A rollout's control ticks as the embeddable controller sees them: at each tick, what each
follower measured (its pose, its leaders' poses as it placed them, their velocities as it heard
them, its desired shape and rate, the obstacles now and a step before, the other robots its
safety filter sensed) and the command the engine gave it. Fed to the
exported controller (``replay.c``), the measurements must give back the commands. Also the
files a replay reads (``replay_data.h``, ``measurements.bin``, ``expected.csv``) and the bound
on how far its commands may be from the rollout's."""

import enum
import math
import struct
import zlib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from formation.control.engine.binding import Sampling
from formation.control.engine.c_literal import c_string
from formation.control.engine.embed import Real
from formation.control.engine.export import config_name
from formation.control.engine.layout import FormationData, obstacle_rows
from formation.control.engine.simulator import Simulator, kernel_set
from formation.control.engine.template import render
from formation.control.engine.trajectory import Trajectory
from formation.control.interface.signals import MEASURED_SIZE, FollowerIn, measured_at
from formation.control.laws.barrier import NEIGHBOUR, FilterParam
from formation.control.laws.slots import NO_COMMAND, Decision, Obstacle, Shared
from formation.control.model.leader import LeaderMotion

PER_FOLLOWER = MEASURED_SIZE
"""A follower's measurement (:data:`~formation.control.interface.signals.MEASURED`)."""
OTHER = NEIGHBOUR - 1
"""Another robot as a filter senses it: its pose and the command it last applied."""
_LEADERS = (FollowerIn.LEADER, FollowerIn.SECOND_LEADER)
_VELOCITIES = (FollowerIn.VELOCITY, FollowerIn.SECOND_VELOCITY)
_DESIRED = measured_at(FollowerIn.DESIRED)
MAGIC = b"FORMREPL"
FORMAT = 2
HEADER = struct.Struct("<8s6I")
"""``measurements.bin``'s header, little-endian: :data:`MAGIC`, :data:`FORMAT`, the ticks, the
followers, the obstacles, the values a row and the CRC-32 (zlib's) of the rows' bytes."""


class ReplayError(ValueError):
    """The rollout is one the replay cannot reproduce: ``message`` says why, ``key`` names the
    scenario's key it comes from (empty: the rollout as a whole)."""

    def __init__(self, message: str, *, key: str = "") -> None:
        super().__init__(message)
        self.message = message
        self.key = key


@dataclass(frozen=True)
class Recording:
    """``t`` (K,) the ticks' times; ``measurements`` (K, F, 17) as :data:`PER_FOLLOWER`;
    ``obstacles`` (K, O, 6) and ``obstacles_before`` (K, O, 6) a step earlier (the same at the
    first); ``neighbours`` (K, F, R − 1, :data:`OTHER`) every other robot as each follower's
    filter sensed it (index order; no command yet: 0); ``commands`` (K, F, 2) what the engine
    commanded; the followers' ``names``, their ``data`` (kernels, gains, shared numbers,
    filter) and the ``tick`` (s)."""

    t: NDArray[np.float64]
    measurements: NDArray[np.float64]
    obstacles: NDArray[np.float64]
    obstacles_before: NDArray[np.float64]
    neighbours: NDArray[np.float64]
    commands: NDArray[np.float64]
    names: tuple[str, ...]
    data: FormationData
    tick: float

    def rows(self) -> NDArray[np.float64]:
        """One row a tick, as ``measurements.bin`` holds them: ``t``, the obstacles now and
        before, each follower's measurement followed by its neighbours, then each follower's
        command (what the replay must give)."""
        ticks, followers = len(self.t), len(self.names)
        sensed = self.neighbours.reshape(ticks, followers, -1)
        return np.concatenate(
            [
                self.t[:, None],
                self.obstacles.reshape(ticks, -1),
                self.obstacles_before.reshape(ticks, -1),
                np.concatenate([self.measurements, sensed], axis=2).reshape(ticks, -1),
                self.commands.reshape(ticks, -1),
            ],
            axis=1,
        )

    def write(self, path: Path) -> None:
        """``measurements.bin``: the :data:`HEADER`, then the rows as little-endian float64."""
        rows = self.rows()
        payload = np.ascontiguousarray(rows, dtype="<f8").tobytes()
        sizes = (len(self.t), len(self.names), self.obstacles.shape[1], rows.shape[1])
        path.write_bytes(HEADER.pack(MAGIC, FORMAT, *sizes, zlib.crc32(payload)) + payload)


def record(
    simulator: Simulator, motion: LeaderMotion, trajectory: Trajectory, dt: float
) -> Recording:
    """The ticks of ``simulator``'s rollout ``trajectory`` at steps of ``dt``, its leader
    driven by ``motion``, its followers on their laws' own shapes. Raises ReplayError for what
    the controller does not take as its input: a velocity estimate (the caller estimates), and
    a diverged rollout."""
    settings, data = simulator.settings, simulator.data
    if settings.sensing is not None and settings.sensing.estimate_velocity:
        raise ReplayError(
            "the replay takes leaders' velocities as heard, not estimated", key="sensing"
        )
    if trajectory.diverged is not None:
        raise ReplayError("the rollout diverged")
    steps = len(trajectory.t) - 1
    lead = np.asarray(motion.stage_controls(dt, steps), dtype=float).reshape(steps, 6)
    sampling = simulator.sampling(lead, dt, steps)
    rows = obstacle_rows(settings.obstacles, dt, steps)
    obstacles = data.obstacles[None] if rows is None else rows
    ticks = 1 if sampling is None else sampling.ticks
    at = np.arange(0, steps + 1, ticks)
    measured = np.zeros((len(at), data.followers, PER_FOLLOWER))
    for n, k in enumerate(at):
        measured[n, :, : _DESIRED.start] = _measure(data, trajectory, int(k), sampling)
    measured[..., _DESIRED] = simulator.laws
    row = np.minimum(at, len(obstacles) - 1)
    if rows is not None and ticks > 1 and data.filter[FilterParam.ENABLED] != 0:
        raise ReplayError(
            "the replay's filter takes a moving obstacle's velocity over a tick, the engine's "
            "over a step",
            key="obstacles",
        )
    recording = Recording(
        t=np.asarray(at * dt, dtype=float),
        measurements=measured,
        obstacles=obstacles[row],
        obstacles_before=obstacles[np.maximum(row - 1, 0)],
        neighbours=np.stack([_sensed(data, trajectory, int(k), sampling) for k in at]),
        commands=trajectory.control[at, 1:],
        names=trajectory.names[1:],
        data=data,
        tick=ticks * dt,
    )
    if not np.isfinite(recording.rows()).all():
        raise ReplayError("the rollout measured or commanded a non-finite number")
    return recording


def _measure(
    data: FormationData, trajectory: Trajectory, k: int, sampling: Sampling | None
) -> NDArray[np.float64]:
    """Each follower's pose, leaders' poses and velocities ``(F, 13)`` at sample ``k``, as the
    engine's driver gives them to the follower's kernel: exact ones the true poses and
    commands, sampled ones what they measured (``formation_observe``)."""
    pose, control = trajectory.pose, trajectory.control
    out = np.zeros((data.followers, _DESIRED.start))
    m = k if sampling is None else max(k - sampling.delay, 0)
    for j in range(data.followers):
        out[j, measured_at(FollowerIn.POSE)] = pose[m, j + 1]
        for slot in range(2):
            i = int(data.leaders[j, slot])
            if i < 0:
                continue
            seen, heard = pose[k, i], control[k, i]
            if sampling is not None:
                noise = sampling.noise[k].reshape(data.followers, 2, -1)[j, slot]
                d = data.gains[j, 0]
                seen = np.asarray(kernel_set().sense(pose[m, j + 1], pose[m, i], noise[:2], d))
                if sampling.delay > 0:
                    early = k - sampling.delay < 0
                    heard = sampling.prior_velocity[i] if early else control[m, i]
                heard = heard + noise[2:4]
            out[j, measured_at(_LEADERS[slot])] = np.ravel(seen)
            out[j, measured_at(_VELOCITIES[slot])] = heard
    return out


def _sensed(
    data: FormationData, trajectory: Trajectory, k: int, sampling: Sampling | None
) -> NDArray[np.float64]:
    """Every other robot ``(F, R − 1, OTHER)`` as each follower's filter senses it at sample
    ``k`` (the driver's ``formation_around``): its pose as measured, and the command it last
    applied, where the pass (the lead robot, then the followers in their order) has decided
    this tick's already."""
    pose, control = trajectory.pose, trajectory.control
    m = k if sampling is None else max(k - sampling.delay, 0)
    applied = np.empty_like(control[k])
    applied[0] = control[k, 0]
    if k > 0:
        applied[1:] = control[k - 1, 1:]
    else:
        start = data.decisions[:, Decision.APPLIED_V : Decision.APPLIED_W + 1]
        applied[1:] = np.where(start > NO_COMMAND / 2, 0.0, start)
    rank = np.empty(data.followers, dtype=np.int64)
    rank[np.asarray(data.order, dtype=np.int64)] = np.arange(data.followers)
    out = np.zeros((data.followers, data.robots - 1, OTHER))
    for j in range(data.followers):
        seen = applied.copy()
        done = np.flatnonzero(rank < rank[j]) + 1
        seen[done] = control[k, done]
        others = [i for i in range(data.robots) if i != j + 1]
        out[j, :, :3] = pose[m, others]
        out[j, :, 3:] = seen[others]
    return out


FLOAT_MAX = 3e38
"""An absent limit in a float build: finite, and beyond any command."""
FLOAT_BOUND = 1e-4
"""m/s and rad/s: a float controller's commands from the double rollout's measurements, on
any target (single precision)."""
M4F_BOUND = 1e-9
"""m/s and rad/s: a double controller on the Cortex-M4F (newlib's ``sin``, ``cos`` and
``atan2`` against glibc's, in the last bits)."""


class Target(enum.Enum):
    """Where the replay runs: the host it was generated on, or a Cortex-M4F under QEMU."""

    HOST = "host"
    CORTEX_M4F = "cortex-m4f"


def replay_bound(real: Real, target: Target) -> float:
    """The largest |commands − expected| (m/s, rad/s) the replay accepts: on the host in double,
    none (bit for bit); the one definition that ``replay_data.h`` and the tests take."""
    if real == "float":
        return FLOAT_BOUND
    return 0.0 if target is Target.HOST else M4F_BOUND


def _number(value: float, real: str) -> str:
    if real == "float" and abs(value) > FLOAT_MAX:
        return repr(math.copysign(FLOAT_MAX, value))
    return repr(float(value))


def _row(values: NDArray[np.float64], real: str) -> str:
    return "{" + ", ".join(_number(v, real) for v in np.ravel(values)) + "}"


def _named(prefix: str, slots: type[enum.IntEnum], values: NDArray[np.float64], real: str) -> str:
    """``values`` as a designated initializer of the header's named slots."""
    return "{" + ", ".join(f"[{prefix}{s.name}] = {_number(values[s], real)}" for s in slots) + "}"


def _own_obstacle(values: NDArray[np.float64], real: str) -> str:
    if not values.any():
        return "{0} /* none */"
    return _named("FORMATION_OBSTACLE_", Obstacle, values, real)


def csv_field(text: str) -> str:
    """``text`` as one CSV field (RFC 4180): quoted, its quotes doubled, where it holds a comma,
    a quote or a line break; as itself otherwise."""
    if any(c in text for c in ',"\r\n'):
        return '"' + text.replace('"', '""') + '"'
    return text


def replay_header(recording: Recording, real: Real = "double") -> str:
    """``replay_data.h``: each follower's configuration by name, as the exported controller's
    ``formation_follower``; the recording's sizes and format; its names as CSV fields (C
    strings, every byte beyond letters and digits escaped); and the bounds the replay keeps."""
    data = recording.data
    followers = [
        render(
            "replay_follower.h.in",
            {
                "CONFIG": config_name(data.configs[j]),
                "GAINS": _row(data.gains[j], real),
                "OWN_OBSTACLE": _own_obstacle(data.own_obstacle[j], real),
                "FILTER": _row(data.filter, real),
                "TICK": _number(recording.tick, real),
            },
        )
        for j in range(data.followers)
    ]
    shared = _named("FORMATION_SHARED_", Shared, data.shared, real).replace(", ", ", \\\n  ")
    host, m4f = (replay_bound(real, t) for t in (Target.HOST, Target.CORTEX_M4F))
    return render(
        "replay_data.h.in",
        {
            "FOLLOWERS": str(data.followers),
            "OBSTACLES": str(recording.obstacles.shape[1]),
            "NEIGHBOURS": str(recording.neighbours.shape[2]),
            "TICKS": str(len(recording.t)),
            "MAGIC": c_string(MAGIC.decode()),
            "FORMAT": str(FORMAT),
            "BOUND_HOST": repr(host),
            "BOUND_M4F": repr(m4f),
            "SHARED": shared,
            "TABLE": ",\n".join(followers),
            "HELD": _row(recording.measurements[0, :, 13], real),
            "NAMES": ",\n  ".join(c_string(csv_field(n)) for n in recording.names),
        },
    )


def write_replay(folder: Path, recording: Recording, real: Real = "double") -> list[Path]:
    """``replay.c``, ``replay_data.h``, ``measurements.bin`` and ``expected.csv`` (the
    engine's commands, as ``commands.csv`` is written) into ``folder``."""
    source = resources.files("formation.control.engine").joinpath("replay.c").read_text()
    paths = [folder / n for n in ("replay.c", "replay_data.h", "measurements.bin", "expected.csv")]
    paths[0].write_text(source)
    paths[1].write_text(replay_header(recording, real))
    recording.write(paths[2])
    lines = ["t,robot,v,w"]
    fields = [csv_field(name) for name in recording.names]
    for n, t in enumerate(recording.t):
        for j, name in enumerate(fields):
            v, w = recording.commands[n, j]
            lines.append(f"{t:.17g},{name},{v:.17g},{w:.17g}")
    paths[3].write_text("\n".join(lines) + "\n")
    return paths
