"""The simulated building and robot: maps, geometry, rendering, guard, dynamics."""

import subprocess
import sys

import numpy as np
import pytest
import yaml
from scipy import ndimage

from minav_core.config import CameraConfig, ParamsError, RobotConfig, WorldConfig, load_params
from minav_core.sim.maps import BUILTIN_MAPS, load_grid, parse_map
from minav_core.sim.robot import Robot, SimBatch, SimRobot, action_to_velocity
from minav_core.sim.world import World

CAM = CameraConfig(width=32, height=32)
ROBOT = RobotConfig()


@pytest.fixture(scope="module")
def simple():
    return World.from_config(WorldConfig(name="simple"))


@pytest.fixture(scope="module")
def simple_batch(simple):
    with SimBatch(simple, ROBOT, CAM, n=2) as batch:
        yield batch


# ---------------------------------------------------------------- maps
@pytest.mark.parametrize("name", sorted(BUILTIN_MAPS))
def test_builtin_maps_are_valid_and_connected(name):
    grid = load_grid(WorldConfig(name=name))
    _, components = ndimage.label(grid == ".")
    assert components == 1
    assert np.all(grid[[0, -1], :] == "#") and np.all(grid[:, [0, -1]] == "#")


def test_builtin_sizes_match_the_paper_and_ogbench():
    area = {name: int((load_grid(WorldConfig(name=name)) == ".").sum()) for name in BUILTIN_MAPS}
    assert 50 <= area["simple"] <= 70 and 150 <= area["complex"] <= 250
    assert area["standard"] < area["simple"]  # same room, with furniture
    assert load_grid(WorldConfig(name="medium")).shape == (8, 8)
    assert load_grid(WorldConfig(name="large")).shape == (9, 12)
    assert BUILTIN_MAPS["medium"][3] == "##...###"  # OGBench medium, row 3: [1,1,0,0,0,1,1,1]
    assert BUILTIN_MAPS["large"][5] == "#..#.#.....#"  # OGBench large, row 5


@pytest.mark.parametrize("rows, what", [
    (["###", "#.", "###"], "rectangular"),
    (["###", "#x#", "###"], "character"),
    (["###", "#o#", "###"], "no free"),
    (["#####", "#...#", "#....", "#####"], "row 2, column 4 is '.' on the map's border"),
    (["#.#"], "border"),
])
def test_bad_custom_maps_name_the_key(rows, what, tmp_path):
    with pytest.raises(ValueError, match="world.custom_map") as err:
        parse_map(rows)
    assert what in str(err.value) and "\n" not in str(err.value)
    # and params.yaml fails at load time, before any stage touches an output
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump({"world": {"name": "custom", "custom_map": rows},
                                    "collect": {"shards": [{"name": "a", "seed": 0, "minutes": 1}]}}))
    with pytest.raises(ParamsError, match="world.custom_map") as err:
        load_params(path)
    assert what in str(err.value) and "\n" not in str(err.value)


def test_custom_map_is_used():
    world = World.from_config(WorldConfig(name="custom", custom_map=["#####", "#..o#", "#####"], cell_size=2.0))
    assert world.extent == (0.0, 10.0, 0.0, 6.0)
    assert world.free_mask.sum() == 2
    assert parse_map(["###", "#.#", "###"]).shape == (3, 3)


# ---------------------------------------------------------------- geometry
def test_is_free_and_free_poses(simple):
    assert simple.is_free(np.array([1.5, 1.5]), 0.15)
    assert not simple.is_free(np.array([0.5, 0.5]), 0.0)  # inside the border wall
    assert not simple.is_free(np.array([1.1, 5.0]), 0.15)  # too close to the west wall
    assert simple.is_free(np.array([1.2, 5.0]), 0.15)
    assert not simple.is_free(np.array([-1.0, 5.0]), 0.0)  # outside the map
    poses = simple.sample_free_poses(np.random.default_rng(0), 500, clearance=0.15)
    assert poses.shape == (500, 3)
    assert simple.is_free(poses[:, :2], 0.15).all()
    assert np.abs(poses[:, 2]).max() <= np.pi
    # uniform over the floor: both halves of the room get about half the poses
    assert 200 < (poses[:, 0] < 5.0).sum() < 300
    np.testing.assert_array_equal(poses, simple.sample_free_poses(np.random.default_rng(0), 500, 0.15))


def test_shortest_path_length():
    world = World.from_config(WorldConfig(name="custom", custom_map=[
        "#####",
        "#...#",
        "###.#",
        "#...#",
        "#####",
    ]))
    assert world.shortest_path_length([1.2, 3.5], [1.7, 3.5]) == pytest.approx(0.5)  # in sight: exact
    # around the wall's corners (3, 3) and (3, 2): never shorter than the true shortest path,
    # at most 3% and 0.1 m per corner longer (geodesic.py); the cell-centre path was 6.0
    around = np.hypot(1.5, 0.5) + 1.0 + np.hypot(1.5, 0.5)
    assert around <= world.shortest_path_length([1.5, 3.5], [1.5, 1.5]) <= 1.03 * around + 0.2
    corner = np.hypot(1.5, 0.5) + np.hypot(0.5, 0.5)
    assert corner <= world.shortest_path_length([1.5, 3.5], [3.5, 2.5]) <= 1.03 * corner + 0.1
    assert world.shortest_path_length([1.5, 3.5], [0.5, 0.5]) == np.inf  # off the floor
    both = world.shortest_path_length(np.array([[1.5, 3.5], [1.5, 3.5]]), np.array([[1.5, 1.5], [2.5, 3.5]]))
    assert both[0] == pytest.approx(world.shortest_path_length([1.5, 3.5], [1.5, 1.5]))
    assert both[1] == pytest.approx(1.0)
    # a disk keeps its clearance from the corners: longer, and a 1 m passage is closed to a 1.2 m disk
    assert world.shortest_path_length([1.5, 3.5], [1.5, 1.5], clearance=0.15) > both[0] + 0.05
    assert world.shortest_path_length([1.5, 3.5], [1.5, 1.5], clearance=0.45) < np.inf
    assert world.shortest_path_length([3.5, 3.5], [3.5, 1.5], clearance=0.6) == np.inf
    room = World.from_config(WorldConfig(name="simple"))
    assert room.shortest_path_length([1.5, 1.5], [3.5, 3.5]) == pytest.approx(2 * np.sqrt(2))  # open floor


def test_shortest_path_brackets_the_exact_detour_around_one_obstacle():
    """Pairs on either side of one obstacle cell: the detour over the nearer corner pair is the
    true shortest path (clearance 0), which the grid result brackets within its error bound."""
    world = World.from_config(WorldConfig(name="custom", custom_map=[
        "#######", "#.....#", "#.....#", "#..o..#", "#.....#", "#.....#", "#######"]))
    rng = np.random.default_rng(0)
    a = np.column_stack([rng.uniform(1.2, 2.8, 50), np.full(50, 3.5)])  # west of the obstacle's row
    b = np.column_stack([rng.uniform(4.2, 5.8, 50), rng.uniform(3.05, 3.95, 50)])  # east of it
    # west-east through the obstacle cell [3, 4] x [3, 4]: over its south-west and south-east
    # corners or its north-west and north-east ones, whichever is shorter
    south = np.hypot(3 - a[:, 0], a[:, 1] - 3) + 1 + np.hypot(b[:, 0] - 4, b[:, 1] - 3)
    north = np.hypot(3 - a[:, 0], 4 - a[:, 1]) + 1 + np.hypot(b[:, 0] - 4, 4 - b[:, 1])
    true = np.minimum(south, north)
    got = world.shortest_path_length(a, b)
    assert np.all(got >= true - 1e-9) and np.all(got <= 1.03 * true + 0.2)  # two corners


def test_mjcf_is_seeded(simple):
    xml = simple.mjcf(ROBOT, CAM)
    assert xml == World.from_config(WorldConfig(name="simple")).mjcf(ROBOT, CAM)
    other = World.from_config(WorldConfig(name="simple", texture_seed=1)).mjcf(ROBOT, CAM)
    assert other != xml
    assert 'castshadow="false"' in xml and 'shadowsize="0"' in xml and 'type="skybox"' in xml
    assert 'name="ego"' in xml and 'name="robot"' in xml


PILLAR = ["#######", "#.....#", "#.....#", "#..#..#", "#.....#", "#.....#", "#######"]  # wall cell (3, 3): x, y in [3, 4]


def test_distinct_wall_faces_are_drawn_panels_one_per_open_face():
    shared = World.from_config(WorldConfig(name="custom", custom_map=PILLAR)).mjcf(ROBOT, CAM)
    distinct = World.from_config(WorldConfig(name="custom", custom_map=PILLAR, wall_faces="distinct")).mjcf(ROBOT, CAM)
    assert "face_" not in shared
    panels = [line for line in distinct.splitlines() if '<geom name="face_' in line]
    # the pillar's 4 faces and the outer wall's 5 x 4 inner faces
    assert len(panels) == 4 + 20 and len({line.split('"')[1] for line in panels}) == len(panels)
    assert all('contype="0" conaffinity="0" group="1"' in line for line in panels)  # drawn, never hit
    assert sum('<material name="face_' in line for line in distinct.splitlines()) == len(panels)


def test_distinct_wall_faces_tell_the_two_sides_of_a_wall_apart():
    # facing the pillar from the north and from the south: with shared faces one picture is the
    # other's mirror image (up to the light), with distinct faces the two sides differ
    poses = np.array([[3.5, 4.6, -np.pi / 2], [3.5, 2.4, np.pi / 2]])
    mirror_gap = {}
    for faces in ("shared", "distinct"):
        world = World.from_config(WorldConfig(name="custom", custom_map=PILLAR, wall_faces=faces))
        with SimBatch(world, ROBOT, CameraConfig(width=64, height=64), n=2) as batch:
            f = batch.render_at(poses).astype(int)[:, 16:48, 16:48]
        mirror_gap[faces] = np.abs(f[0] - f[1][:, ::-1]).mean()
    assert mirror_gap["distinct"] > 1.5 * mirror_gap["shared"]


def test_distinct_wall_faces_leave_the_guard_and_contacts_alone():
    ends = []
    for faces in ("shared", "distinct"):
        world = World.from_config(WorldConfig(name="custom", custom_map=PILLAR, wall_faces=faces))
        with SimRobot(world, ROBOT, CAM) as robot:
            robot.reset([1.5, 3.5, 0.0])  # facing east, the pillar's west face at x = 3
            for _ in range(12):
                robot.send([1.0, 0.0, 0.0])
                robot.step()
            ends.append(robot.pose.copy())
    np.testing.assert_array_equal(ends[0], ends[1])


# ---------------------------------------------------------------- rendering
def test_frames_are_deterministic_and_places_differ(simple, simple_batch):
    poses = np.array([[2.0, 2.0, 0.3], [7.0, 6.0, 2.5]])
    simple_batch.reset(poses)
    frames = simple_batch.observe().copy()
    assert frames.shape == (2, 32, 32, 3) and frames.dtype == np.uint8
    assert frames.std() > 10  # textured, not blank
    assert np.abs(frames[0].astype(int) - frames[1]).mean() > 10  # two places look different
    np.testing.assert_array_equal(simple_batch.render_at(poses), frames)
    with SimBatch(simple, ROBOT, CAM, n=2) as again:
        again.reset(poses)
        np.testing.assert_array_equal(again.observe(), frames)
    other = World.from_config(WorldConfig(name="simple", texture_seed=5))
    with SimBatch(other, ROBOT, CAM, n=1) as reseeded:
        assert not np.array_equal(reseeded.render_at(poses[:1]), frames[:1])


def test_observing_some_robots_renders_only_those_and_the_same_frames(simple, simple_batch, monkeypatch):
    poses = np.array([[2.0, 2.0, 0.3], [7.0, 6.0, 2.5]])
    simple_batch.reset(poses)
    every = simple_batch.observe().copy()
    simple_batch.step(np.zeros((2, 3)))
    rendered = []
    render = simple_batch._render
    monkeypatch.setattr(simple_batch, "_render", lambda d, out: (rendered.append(d), render(d, out)))
    second = simple_batch.observe(np.array([1]))
    assert second.shape == (1, 32, 32, 3) and rendered == [simple_batch.data[1]]  # robot 0 not rendered
    np.testing.assert_array_equal(simple_batch.observe()[1], second[0])  # the cached frame, not a second render
    assert len(rendered) == 2  # robot 0 rendered once when all were asked for
    simple_batch.reset(poses)
    np.testing.assert_array_equal(simple_batch.observe(np.array([1, 0])), every[[1, 0]])


def test_frames_are_identical_across_processes(simple, simple_batch):
    code = ("import numpy as np, hashlib; from minav_core.config import *; from minav_core.sim.world import World;"
            "from minav_core.sim.robot import SimBatch;"
            "b = SimBatch(World.from_config(WorldConfig(name='simple')), RobotConfig(), CameraConfig(width=32, height=32));"
            "print(hashlib.sha256(b.render_at(np.array([[3.0, 4.0, 1.0], [6.5, 2.5, -2.0]])).tobytes()).hexdigest())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    import hashlib
    here = simple_batch.render_at(np.array([[3.0, 4.0, 1.0], [6.5, 2.5, -2.0]]))
    assert out == hashlib.sha256(here.tobytes()).hexdigest()


# ---------------------------------------------------------------- dynamics and guard
def test_action_mapping():
    vx, vy, wz = action_to_velocity(np.array([[-1, -1, -1], [1, 1, 1], [0, 0, 0], [5, 0, 0]]), ROBOT)
    np.testing.assert_allclose(vx, [0, ROBOT.vx_max, ROBOT.vx_max / 2, ROBOT.vx_max])
    np.testing.assert_allclose(vy, [-ROBOT.vy_max, ROBOT.vy_max, 0, 0])
    np.testing.assert_allclose(wz, [-ROBOT.w_max, ROBOT.w_max, 0, 0])


def test_robot_frame_motion_and_smoothing(simple):
    with SimRobot(simple, ROBOT, CAM) as robot:
        assert isinstance(robot, Robot)
        robot.reset([3.0, 3.0, np.pi / 2])  # facing north
        robot.send([1.0, 0.0, 0.0])
        robot.step()
        first = robot.pose[1] - 3.0
        assert 0.5 * ROBOT.vx_max / ROBOT.control_hz < first < ROBOT.vx_max / ROBOT.control_hz  # smoothing lag
        robot.step()
        robot.step()
        y = robot.pose[1]
        robot.step()
        assert robot.pose[1] - y == pytest.approx(ROBOT.vx_max / ROBOT.control_hz, rel=0.03)  # steady speed
        assert abs(robot.pose[0] - 3.0) < 1e-3 and robot.pose[2] == pytest.approx(np.pi / 2, abs=1e-3)
        np.testing.assert_allclose(robot.executed, [1.0, 0.0, 0.0])
        robot.send([-1.0, 0.0, 1.0])  # turn on the spot
        for _ in range(4):
            robot.step()
        turned = (robot.pose[2] - np.pi / 2 + np.pi) % (2 * np.pi) - np.pi
        assert 1.5 < turned < ROBOT.w_max * 2.0 + 1e-6  # 2 s at w_max, minus the smoothing lag
        robot.send([-1.0, 0.0, 0.0])  # stop and let the smoothed yaw rate decay
        for _ in range(3):
            robot.step()
        # sideways: vy > 0 is to the robot's left
        yaw = robot.pose[2]
        start = robot.pose[:2].copy()
        robot.send([-1.0, 1.0, 0.0])
        for _ in range(3):
            robot.step()
        moved = robot.pose[:2] - start
        left = np.array([-np.sin(yaw), np.cos(yaw)])
        assert moved @ left > 0.2 and abs(moved @ np.array([np.cos(yaw), np.sin(yaw)])) < 0.02


def test_guard_stops_forward_motion_before_the_wall(simple):
    with SimRobot(simple, ROBOT, CAM) as robot:
        robot.reset([5.0, 5.0, 0.0])  # the east wall's face is at x = 9
        xs, executed = [], []
        for _ in range(25):
            robot.send([1.0, 0.0, 0.0])
            robot.step()
            xs.append(robot.pose[0])
            executed.append(robot.executed.copy())
            assert robot.batch.data[0].ncon == 0  # never touches the wall
        xs = np.array(xs)
        assert xs.max() < 9.0 - ROBOT.radius
        assert xs[-1] > 9.0 - ROBOT.radius - ROBOT.guard_distance - ROBOT.vx_max / ROBOT.control_hz
        assert np.ptp(xs[-5:]) < 1e-3  # stopped
        assert executed[0][0] == 1.0 and executed[-1][0] == -1.0  # the recorded action is the guarded one
        assert robot.batch.guard_hits[0]
        # turning away frees it again
        robot.send([-1.0, 0.0, 1.0])
        for _ in range(4):
            robot.step()
        robot.send([1.0, 0.0, 0.0])
        robot.step()
        assert robot.executed[0] == 1.0


def test_guard_stops_sideways_motion_before_the_wall(simple):
    with SimRobot(simple, ROBOT, CAM) as robot:
        robot.reset([5.0, 8.0, 0.0])  # facing east, the north wall's face at y = 9 is to the left
        for _ in range(12):
            robot.send([-1.0, 1.0, 0.0])  # full sway left: the guard looks where the robot moves
            robot.step()
            assert robot.batch.data[0].ncon == 0  # never touches the wall
        assert 9.0 - ROBOT.radius - ROBOT.guard_distance - ROBOT.vy_max / ROBOT.control_hz < robot.pose[1] < 9.0 - ROBOT.radius
        assert robot.batch.guard_hits[0] and robot.executed[1] == 0.0  # the recorded action is the guarded one


def test_walls_block_sideways_motion_without_a_guard(simple):
    unguarded = RobotConfig(guard_distance=0.0)
    with SimRobot(simple, unguarded, CAM) as robot:
        robot.reset([5.0, 8.0, 0.0])
        for _ in range(12):
            robot.send([-1.0, 1.0, 0.0])
            robot.step()
            assert robot.pose[1] < 9.0 - ROBOT.radius + 0.02  # soft contact: at most 2 cm
        assert robot.pose[1] > 9.0 - ROBOT.radius - 0.05  # it did reach the wall


def test_batch_steps_robots_independently(simple_batch):
    simple_batch.reset(np.array([[3.0, 3.0, 0.0], [6.0, 6.0, np.pi]]))
    simple_batch.step(np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]]))
    poses = simple_batch.poses
    assert poses[0, 0] > 3.1 and poses[1, 0] == pytest.approx(6.0, abs=1e-6)
    np.testing.assert_allclose(simple_batch.executed, [[1, 0, 0], [-1, 0, 0]])
