"""Item 5's small proof: a simulated exploration written by the project as the ROS 2 bag a robot
records (JPEG frames, /cmd_vel at 20 Hz, /odom from the wheel odometer model) imports into the
shard the simulator collected natively: the same episodes, commands and odometry, and frames
that differ only by the JPEG compression."""

import numpy as np
import pytest

from minav_core import store
from minav_core.config import Params
from minav_core.control import velocity_to_action
from tests.pipeline_params import tiny_params

pytest.importorskip("rosbags")

from minav_core.importers import import_source, write_imported_shard  # noqa: E402
from minav_core.importers.bagwriter import jpeg, write_exploration_bag  # noqa: E402
from minav_core.importers.images import encoded_image_to_rgb  # noqa: E402


@pytest.fixture(scope="module")
def native():
    from minav_core.collect import explore
    from minav_core.sim.world import World

    raw = tiny_params()
    raw["collect"].update(episode_steps=10, episode_start="continue")
    raw["ingest"].update(image_topic="/camera/image_raw/compressed", min_episode_steps=4)
    params = Params.model_validate(raw)
    sim = explore(World.from_config(params.world), params.robot, params.camera, params.collect, seed=4, n_steps=30,
                  odometer=params.odometer)
    return params, sim


def test_a_simulated_bag_imports_as_the_native_shard(native, tmp_path):
    params, sim = native
    bag = write_exploration_bag(tmp_path / "sim_bag", sim, params, quality=90)
    log = import_source(bag, params)
    np.testing.assert_array_equal(log.alignment.episode_ends, sim.episode_ends)  # cut at the same places
    assert log.continuous and log.source["odometry"] == "topic '/odom' (nav_msgs/msg/Odometry)"
    # commands: the executed ones, back through the inverse mapping
    np.testing.assert_allclose(velocity_to_action(*log.alignment.velocity.T, params.robot), sim.actions, atol=1e-5)
    # odometry: the odometer's readings, row for row (across the episode ends too: one drive)
    np.testing.assert_allclose(log.odometry, sim.odometry, atol=2e-5)
    # frames: exactly the JPEG a camera driver would publish, decoded; close to the rendered ones
    np.testing.assert_array_equal(log.frames, np.stack([encoded_image_to_rgb(jpeg(f, 90)) for f in sim.frames]))
    assert np.abs(log.frames.astype(int) - sim.frames.astype(int)).mean() < 8  # 32x32 JPEG, 4:2:0 chroma
    write_imported_shard(tmp_path / "sim.zarr", log, params)
    shard = store.open_trajectory_shard(tmp_path / "sim.zarr")
    assert shard.attrs["episode_start"] == "continue" and shard.attrs["clipped_fraction"] == 0.0
    assert shard.attrs["source_image_size"] == [params.camera.height, params.camera.width]
    np.testing.assert_allclose(shard.odometry, sim.odometry, atol=2e-5)
