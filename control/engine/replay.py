"""A rollout's control ticks as the embeddable controller sees them: at each tick, what each
follower measured (its pose, its leaders' poses as it placed them, their velocities as it heard
them, its desired shape and rate, the obstacles) and the command the engine gave it. Fed to the
exported controller (``replay.c``), the measurements must give back the commands."""

import json
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from formation.control.engine.binding import Sampling
from formation.control.engine.layout import FormationData, obstacle_rows
from formation.control.engine.simulator import Simulator, kernel_set
from formation.control.engine.trajectory import Trajectory
from formation.control.laws.slots import DESIRED
from formation.control.model.leader import LeaderMotion

PER_FOLLOWER = 3 + 6 + 4 + DESIRED
"""A follower's measurement: its pose, two leader poses, two leader velocities, desired."""


class ReplayError(ValueError):
    """The rollout is one the replay cannot reproduce (``message`` says why)."""


@dataclass(frozen=True)
class Recording:
    """``t`` (K,) the ticks' times; ``measurements`` (K, F, 17) as :data:`PER_FOLLOWER`;
    ``obstacles`` (K, O, 6); ``commands`` (K, F, 2) what the engine commanded; the followers'
    ``names``, their ``data`` (kernels, gains, shared numbers) and the ``tick`` (s)."""

    t: NDArray[np.float64]
    measurements: NDArray[np.float64]
    obstacles: NDArray[np.float64]
    commands: NDArray[np.float64]
    names: tuple[str, ...]
    data: FormationData
    tick: float

    def rows(self) -> NDArray[np.float64]:
        """One row a tick, as ``measurements.bin`` holds them: ``t``, the obstacles, then
        each follower's measurement."""
        ticks = len(self.t)
        return np.concatenate(
            [
                self.t[:, None],
                self.obstacles.reshape(ticks, -1),
                self.measurements.reshape(ticks, -1),
            ],
            axis=1,
        )

    def write(self, path: Path) -> None:
        """``measurements.bin``: the rows as little-endian float64."""
        path.write_bytes(np.ascontiguousarray(self.rows(), dtype="<f8").tobytes())


def record(
    simulator: Simulator, motion: LeaderMotion, trajectory: Trajectory, dt: float
) -> Recording:
    """The ticks of ``simulator``'s rollout ``trajectory`` at steps of ``dt``, its leader
    driven by ``motion``, its followers on their laws' own shapes. Raises ReplayError for what
    the controller does not take as its input: a velocity estimate (the caller estimates), and
    a diverged rollout."""
    settings, data = simulator.settings, simulator.data
    if settings.sensing is not None and settings.sensing.estimate_velocity:
        raise ReplayError("the replay takes leaders' velocities as heard, not estimated")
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
        measured[n, :, :13] = _measure(data, trajectory, int(k), sampling)
    measured[..., 13:] = simulator.laws
    return Recording(
        t=np.asarray(at * dt, dtype=float),
        measurements=measured,
        obstacles=obstacles[np.minimum(at, len(obstacles) - 1)],
        commands=trajectory.control[at, 1:],
        names=trajectory.names[1:],
        data=data,
        tick=ticks * dt,
    )


def _measure(
    data: FormationData, trajectory: Trajectory, k: int, sampling: Sampling | None
) -> NDArray[np.float64]:
    """Each follower's pose, leaders' poses and velocities ``(F, 13)`` at sample ``k``, as the
    engine's driver gives them to the follower's kernel: exact ones the true poses and
    commands, sampled ones what they measured (``formation_observe``)."""
    pose, control = trajectory.pose, trajectory.control
    out = np.zeros((data.followers, 13))
    m = k if sampling is None else max(k - sampling.delay, 0)
    for j in range(data.followers):
        out[j, 0:3] = pose[m, j + 1]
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
            out[j, 3 + 3 * slot : 6 + 3 * slot] = np.ravel(seen)
            out[j, 9 + 2 * slot : 11 + 2 * slot] = heard
    return out


FLOAT_MAX = 3e38
"""An absent limit in a float build: finite, and beyond any command."""


def _number(value: float, real: str) -> str:
    if real == "float" and abs(value) > FLOAT_MAX:
        return repr(math.copysign(FLOAT_MAX, value))
    return repr(float(value))


def _row(values: NDArray[np.float64], real: str) -> str:
    return "{" + ", ".join(_number(v, real) for v in np.ravel(values)) + "}"


def replay_header(recording: Recording, real: str = "double") -> str:
    """``replay_data.h``: each follower's configuration, named as the exported controller's
    ``formation_follower``, and the recording's sizes."""
    data = recording.data
    followers = []
    for j in range(data.followers):
        fields = [
            str(int(data.kernel[j])),
            _row(data.gains[j], real),
            _row(data.own_obstacle[j], real),
            _row(data.shared, real),
            _number(recording.tick, real),
        ]
        followers.append("  {" + ", ".join(fields) + "}")
    held = _row(recording.measurements[0, :, 13], real)
    names = ", ".join(json.dumps(n) for n in recording.names)
    table = ",\n".join(followers)
    return f"""/* Generated by `formation codegen --scenario`: the replayed rollout's followers. */
#define REPLAY_FOLLOWERS {data.followers}
#define REPLAY_OBSTACLES {recording.obstacles.shape[1]}
#define REPLAY_TICKS {len(recording.t)}
static const formation_follower replay_followers[REPLAY_FOLLOWERS] = {{
{table}
}};
static const casadi_real replay_held[REPLAY_FOLLOWERS] = {held};
static const char* const replay_names[REPLAY_FOLLOWERS] = {{{names}}};
"""


def write_replay(folder: Path, recording: Recording, real: str = "double") -> list[Path]:
    """``replay.c``, ``replay_data.h``, ``measurements.bin`` and ``expected.csv`` (the
    engine's commands, as ``commands.csv`` is written) into ``folder``."""
    source = resources.files("formation.control.engine").joinpath("replay.c").read_text()
    paths = [folder / n for n in ("replay.c", "replay_data.h", "measurements.bin", "expected.csv")]
    paths[0].write_text(source)
    paths[1].write_text(replay_header(recording, real))
    recording.write(paths[2])
    lines = ["t,robot,v,w"]
    for n, t in enumerate(recording.t):
        for j, name in enumerate(recording.names):
            v, w = recording.commands[n, j]
            lines.append(f"{t:.17g},{name},{v:.17g},{w:.17g}")
    paths[3].write_text("\n".join(lines) + "\n")
    return paths
