"""The collision check's lengths, taken coordinate by coordinate (a quarter of their cost), are
NumPy's norms of the stacked vectors to the bit: every gap and bound it reports is unchanged."""

import numpy as np

from formation.control.analysis import collision
from formation.control.model.geometry import planar_length


def test_lengths_and_pair_gaps_equal_numpys_norms_bit_for_bit():
    rng = np.random.default_rng(7)
    for scale in (1e-9, 1.0, 1e3, 1e150):
        pose = rng.standard_normal((301, 5, 3)) * scale  # xy a strided view, as a rollout's
        xy = pose[..., :2]
        d = np.diff(xy, axis=0)
        assert np.array_equal(planar_length(d[..., 0], d[..., 1]), np.linalg.norm(d, axis=-1))
        i, j = np.triu_indices(5, k=1)
        expected = np.linalg.norm(xy[:, i] - xy[:, j], axis=-1) - 2 * 0.15
        assert np.array_equal(collision._pair_gaps(xy, i, j, 0.15), expected)


def test_a_check_without_the_bound_between_samples_finds_the_same_gaps_and_contacts():
    """The sweep asks for no bound between samples (an outcome does not keep it): the gaps at
    the samples and the contacts are those of the full check, and the bound is None."""
    from formation.control.engine.trajectory import Trajectory
    from formation.control.model.obstacles import Disc, Wall

    rng = np.random.default_rng(3)
    samples, robots = 201, 4
    pose = np.cumsum(rng.standard_normal((samples, robots, 3)) * 0.05, axis=0)
    pose[:, :, :2] += rng.uniform(-0.6, 0.6, (1, robots, 2))  # close enough to touch
    control = rng.standard_normal((samples, robots, 2))
    nothing = np.zeros((samples, robots))
    trajectory = Trajectory(
        t=np.arange(samples) * 0.05,
        pose=pose,
        control=control,
        sin_gap=nothing * np.nan,
        mode=nothing.astype(np.int8),
        obstacle=nothing.astype(np.int8) - 1,
        names=tuple(f"R{k}" for k in range(robots)),
    )
    obstacles = (Disc((0.3, -0.2), 0.2, velocity=(0.1, 0.0)),)
    walls = (Wall((-0.5, 0.4), (1.0, 0.1), 0.3),)
    full = collision.check_collisions(trajectory, 0.15, obstacles, walls)
    fast = collision.check_collisions(trajectory, 0.15, obstacles, walls, between_samples=False)
    assert full.contacts and full.clearance.between_samples is not None
    assert fast.contacts == full.contacts
    assert fast.clearance.robot_robot == full.clearance.robot_robot
    assert fast.clearance.robot_obstacle == full.clearance.robot_obstacle
    assert fast.clearance.between_samples is None
