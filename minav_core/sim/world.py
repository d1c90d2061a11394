"""A building made from a map: geometry queries and the MuJoCo scene (MJCF).

Frame: x grows east along map columns, y grows north; cell (row r, col c) of an R-row map
spans x in [c, c+1] * cell_size and y in [R-1-r, R-r] * cell_size, so the map's extent is
(0, C*cell_size, 0, R*cell_size) and row 0 is the north edge.

Scene: every wall cell that borders the floor gets its own seeded material (MuJoCo builtin
checker / gradient / flat texture, random colours, optional edge / cross / random marks,
random repeat), on all its faces (`wall_faces` shared) or, with `wall_faces` distinct, one per
face that borders the floor: a wall one cell thick then looks different from its two sides,
as the two rooms of a real wall do (with shared faces a wall cell seen from opposite sides is
the same picture, the false loop closures of `medium` and `complex`); the face panels are
drawn only (the collision guard's rays and the walls' contacts stay the boxes'). With
`wall_materials` n > 0 every wall cell (or face) instead takes one of n seeded materials, as the
repeated paint of a real building: walls far apart then look alike (the generated buildings of
docs/buildings.md). Obstacles are
lower boxes with their own seeded materials, the floor is a tiled checker and the sky a gradient
box. Lights cast no shadows and the offscreen buffer has no multisampling (textures are
mipmapped anyway): both cost far more than they show in software rendering (docs/decisions.md,
"world"). The same `texture_seed` gives the same MJCF bytes.
"""

from __future__ import annotations

import colorsys
import math
from dataclasses import dataclass, field

import numpy as np
from .geodesic import FloorGrid
from .maps import FREE, OBSTACLE, WALL, load_grid

# Geom groups: walls and obstacles are what the collision guard's rays see; the robot's
# own body is in a group the default renderer option hides (the ego camera sits inside it).
SOLID_GROUP, FACE_GROUP, FLOOR_GROUP, ROBOT_GROUP = 0, 1, 2, 3
ROBOT_MASS = 10.0  # kg; only the actuator gains depend on it
OBSTACLE_HEIGHT_FRACTION = 0.5  # furniture height as a fraction of the wall height
OBSTACLE_FOOTPRINT = 0.9  # furniture side as a fraction of the cell side
ACTUATOR_TAU = 0.03  # s, time constant of the velocity servos that drive the joints
ACCEL_LIMIT = 40.0  # m/s2 and rad/s2: servo force limits, so walls win and stops are quick
TEXTURE_PIXELS = 64  # side of each builtin wall texture
FACE_OFFSET = 0.001  # m: a distinct face panel's half thickness and its gap from the wall box
FACE_NORMALS = {(-1, 0): (0, 1), (1, 0): (0, -1), (0, -1): (-1, 0), (0, 1): (1, 0)}  # (d row, d col) -> (x, y)


def robot_body_height(wall_height: float) -> float:
    """Height of the robot's body centre (and of the guard's rays): below furniture tops."""
    return min(0.12, 0.25 * wall_height)


@dataclass
class World:
    name: str
    grid: np.ndarray  # [rows, cols] of '#', '.', 'o'
    cell_size: float
    wall_height: float
    texture_seed: int
    wall_faces: str = "shared"
    wall_materials: int = 0  # 0: every wall cell (face) its own material; n: drawn from n shared ones
    _dist_cache: dict = field(default_factory=dict, repr=False)

    @classmethod
    def from_config(cls, cfg) -> "World":
        return cls(cfg.name, load_grid(cfg), float(cfg.cell_size), float(cfg.wall_height), int(cfg.texture_seed),
                   str(cfg.wall_faces), int(cfg.wall_materials))

    # ------------------------------------------------------------ geometry
    @property
    def shape(self) -> tuple[int, int]:
        return self.grid.shape

    @property
    def extent(self) -> tuple[float, float, float, float]:
        rows, cols = self.grid.shape
        return 0.0, cols * self.cell_size, 0.0, rows * self.cell_size

    @property
    def free_mask(self) -> np.ndarray:
        return self.grid == FREE

    def describe(self) -> dict:
        """JSON-ready description for shard attrs and checkpoints (wall_materials only where set,
        so the worlds of before it describe themselves as they did)."""
        shared = {"wall_materials": self.wall_materials} if self.wall_materials else {}
        return {"name": self.name, "cell_size": self.cell_size, "wall_height": self.wall_height,
                "texture_seed": self.texture_seed, "wall_faces": self.wall_faces, **shared,
                "map": ["".join(r) for r in self.grid]}

    def cell_of(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Integer (row, col) of points [..., 2]; may fall outside the grid."""
        xy = np.asarray(xy, dtype=float)
        col = np.floor(xy[..., 0] / self.cell_size).astype(np.int64)
        row = self.grid.shape[0] - 1 - np.floor(xy[..., 1] / self.cell_size).astype(np.int64)
        return row, col

    def cell_center(self, row: np.ndarray, col: np.ndarray) -> np.ndarray:
        rows = self.grid.shape[0]
        return np.stack([(np.asarray(col) + 0.5) * self.cell_size,
                         (rows - np.asarray(row) - 0.5) * self.cell_size], axis=-1)

    def _walkable(self, row: np.ndarray, col: np.ndarray) -> np.ndarray:
        rows, cols = self.grid.shape
        inside = (row >= 0) & (row < rows) & (col >= 0) & (col < cols)
        free = self.free_mask[np.clip(row, 0, rows - 1), np.clip(col, 0, cols - 1)]
        return inside & free

    def is_free(self, xy: np.ndarray, clearance: float = 0.0) -> np.ndarray:
        """bool [...]: the disk of radius `clearance` around each point lies on free cells."""
        xy = np.asarray(xy, dtype=float)
        row, col = self.cell_of(xy)
        ok = self._walkable(row, col)
        reach = int(math.ceil(clearance / self.cell_size))
        rows = self.grid.shape[0]
        cs = self.cell_size
        for dr in range(-reach, reach + 1):
            for dc in range(-reach, reach + 1):
                if dr == 0 and dc == 0:
                    continue
                r2, c2 = row + dr, col + dc
                blocked = ~self._walkable(r2, c2)
                # distance from the point to that cell's square
                x0, y0 = c2 * cs, (rows - 1 - r2) * cs
                dx = np.maximum(np.maximum(x0 - xy[..., 0], xy[..., 0] - (x0 + cs)), 0.0)
                dy = np.maximum(np.maximum(y0 - xy[..., 1], xy[..., 1] - (y0 + cs)), 0.0)
                ok &= ~(blocked & (dx * dx + dy * dy < clearance * clearance))
        return ok

    def sample_free_poses(self, rng: np.random.Generator, n: int, clearance: float) -> np.ndarray:
        """float [n, 3] poses (x, y, yaw), uniform over the floor area that has `clearance`."""
        cells = np.argwhere(self.free_mask)
        found: list[np.ndarray] = []
        total = 0
        for _ in range(1000):
            if total >= n:
                break
            m = max(2 * (n - total), 64)
            pick = cells[rng.integers(len(cells), size=m)]
            corner = self.cell_center(pick[:, 0], pick[:, 1]) - 0.5 * self.cell_size
            xy = corner + rng.uniform(0.0, self.cell_size, size=(m, 2))
            xy = xy[self.is_free(xy, clearance)]
            found.append(xy)
            total += len(xy)
        if total < n:
            raise ValueError(f"world {self.name}: no free floor with clearance {clearance:g} m "
                             f"(robot.radius too large for world.cell_size?)")
        xy = np.concatenate(found)[:n]
        yaw = rng.uniform(-np.pi, np.pi, size=n)
        return np.column_stack([xy, yaw])

    # ------------------------------------------------------------ shortest paths
    def shortest_path_length(self, a_xy, b_xy, clearance: float = 0.0):
        """Metres of the shortest path from a to b along which a disk of radius `clearance`
        stays on the free floor (geodesic.py: exact where the straight segment is free, else
        never shorter and about 3% plus a few centimetres per corner longer); inf when a point
        is off that floor or unreachable.
        Accepts [2] (returns float) or [m, 2] pairs."""
        a = np.atleast_2d(np.asarray(a_xy, dtype=float))
        b = np.atleast_2d(np.asarray(b_xy, dtype=float))
        a, b = (np.ascontiguousarray(v) for v in np.broadcast_arrays(a, b))
        key = ("floor", float(clearance))
        if key not in self._dist_cache:
            self._dist_cache[key] = FloorGrid(self.is_free, self.extent, self.cell_size, float(clearance))
        out = self._dist_cache[key].path_length(a, b)
        return float(out[0]) if np.ndim(a_xy) == 1 and np.ndim(b_xy) == 1 else out

    # ------------------------------------------------------------ MuJoCo scene
    def _visible_solid_cells(self) -> list[tuple[int, int, str]]:
        """Wall cells with a non-wall 4-neighbour (the others can never be seen or touched), and obstacles."""
        g = self.grid
        padded = np.pad(g, 1, constant_values=WALL)
        open_nb = np.zeros(g.shape, dtype=bool)
        for dr, dc in [(-1, 0), (1, 0), (0, -1), (0, 1)]:
            open_nb |= padded[1 + dr:1 + dr + g.shape[0], 1 + dc:1 + dc + g.shape[1]] != WALL
        keep = ((g == WALL) & open_nb) | (g == OBSTACLE)
        return [(int(r), int(c), str(g[r, c])) for r, c in np.argwhere(keep)]

    def _open_faces(self, r: int, c: int) -> list[tuple[str, tuple[int, int]]]:
        """The faces of wall cell (r, c) that border a non-wall cell: (geom name, outward normal (x, y))."""
        rows, cols = self.grid.shape
        return [(f"face_{r}_{c}_{'nsew'[k]}", FACE_NORMALS[(dr, dc)])
                for k, (dr, dc) in enumerate([(-1, 0), (1, 0), (0, 1), (0, -1)])
                if 0 <= r + dr < rows and 0 <= c + dc < cols and self.grid[r + dr, c + dc] != WALL]

    def mjcf(self, robot, camera) -> str:
        """MJCF of the building and the robot (body `robot`: slide x, slide y, hinge yaw; camera `ego`)."""
        rng = np.random.default_rng(self.texture_seed)
        xmin, xmax, ymin, ymax = self.extent
        cs, h = self.cell_size, self.wall_height
        extent = max(xmax - xmin, ymax - ymin)
        assets, geoms = [], []
        # look-alike wall materials from a generator of their own: without them the draws (and bytes) are as before
        palette_rng = np.random.default_rng([self.texture_seed, 1])
        palette = [f"wallmat_{k}" for k in range(self.wall_materials)]
        assets += [_random_material(palette_rng, m, furniture=False) for m in palette]

        def wall_material(name: str) -> str:
            if palette:
                return palette[int(palette_rng.integers(len(palette)))]
            assets.append(_random_material(rng, name, furniture=False))
            return name

        for r, c, kind in self._visible_solid_cells():
            name = f"{'wall' if kind == WALL else 'obst'}_{r}_{c}"
            if kind == WALL:
                material = wall_material(name)
            else:
                assets.append(_random_material(rng, name, furniture=True))
                material = name
            cx, cy = self.cell_center(r, c)
            if kind == WALL:
                half = (cs / 2, cs / 2, h / 2)
            else:
                oh = OBSTACLE_HEIGHT_FRACTION * h
                half = (OBSTACLE_FOOTPRINT * cs / 2, OBSTACLE_FOOTPRINT * cs / 2, oh / 2)
            geoms.append(f'<geom name="{name}" type="box" pos="{_f(cx)} {_f(cy)} {_f(half[2])}" '
                         f'size="{_f(half[0])} {_f(half[1])} {_f(half[2])}" material="{material}" '
                         f'group="{SOLID_GROUP}"/>')
            if kind == WALL and self.wall_faces == "distinct":
                for face, (nx, ny) in self._open_faces(r, c):
                    face_material = wall_material(face)
                    reach = cs / 2 + FACE_OFFSET
                    size = (FACE_OFFSET if nx else cs / 2, FACE_OFFSET if ny else cs / 2, h / 2)
                    geoms.append(f'<geom name="{face}" type="box" pos="{_f(cx + nx * reach)} {_f(cy + ny * reach)} '
                                 f'{_f(h / 2)}" size="{_f(size[0])} {_f(size[1])} {_f(size[2])}" material="{face_material}" '
                                 f'contype="0" conaffinity="0" group="{FACE_GROUP}"/>')
        floor_rgb = [_hsv(rng.uniform(0, 1), rng.uniform(0.05, 0.25), v) for v in (0.55, 0.42)]
        z = robot_body_height(h)
        radius = robot.radius
        izz = 0.5 * ROBOT_MASS * radius ** 2
        kv_lin, kv_yaw = ROBOT_MASS / ACTUATOR_TAU, izz / ACTUATOR_TAU
        f_lin, f_yaw = ACCEL_LIMIT * ROBOT_MASS, ACCEL_LIMIT * izz
        return "\n".join([
            f'<mujoco model="minav-{self.name}">',
            f'  <option timestep="{_f(robot.physics_dt)}" gravity="0 0 0" integrator="implicitfast"/>',
            f'  <statistic extent="{_f(extent)}" center="{_f(xmax / 2)} {_f(ymax / 2)} {_f(h / 2)}"/>',
            '  <visual>',
            f'    <global offwidth="{camera.width}" offheight="{camera.height}"/>',
            '    <quality shadowsize="0" offsamples="0"/>',
            '    <headlight ambient="0.35 0.35 0.35" diffuse="0.35 0.35 0.35" specular="0 0 0"/>',
            f'    <map znear="{_f(0.02 / extent)}" zfar="{_f(4.0)}"/>',
            '  </visual>',
            '  <asset>',
            '    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.7 0.9" rgb2="0.1 0.12 0.2" '
            'width="64" height="384"/>',
            f'    <texture name="floor" type="2d" builtin="checker" rgb1="{_rgb(floor_rgb[0])}" '
            f'rgb2="{_rgb(floor_rgb[1])}" mark="edge" markrgb="0.25 0.25 0.25" width="{TEXTURE_PIXELS}" '
            f'height="{TEXTURE_PIXELS}"/>',
            f'    <material name="floor" texture="floor" texrepeat="{_f(1 / cs)} {_f(1 / cs)}" texuniform="true" '
            'specular="0" shininess="0" reflectance="0"/>',
            *[f"    {a}" for a in assets],
            '  </asset>',
            '  <worldbody>',
            '    <light name="sun" directional="true" castshadow="false" pos="0 0 10" dir="0.3 0.5 -1" '
            'diffuse="0.5 0.5 0.5" specular="0 0 0"/>',
            f'    <geom name="floor" type="plane" pos="{_f(xmax / 2)} {_f(ymax / 2)} 0" '
            f'size="{_f(xmax / 2)} {_f(ymax / 2)} 0.1" material="floor" contype="0" conaffinity="0" '
            f'group="{FLOOR_GROUP}"/>',
            *[f"    {g}" for g in geoms],
            '    <body name="robot" pos="0 0 0">',
            '      <joint name="x" type="slide" axis="1 0 0" damping="0" armature="0.01"/>',
            '      <joint name="y" type="slide" axis="0 1 0" damping="0" armature="0.01"/>',
            '      <joint name="yaw" type="hinge" axis="0 0 1" damping="0" armature="0.001"/>',
            f'      <geom name="robot_body" type="cylinder" size="{_f(radius)} {_f(0.8 * z)}" pos="0 0 {_f(z)}" '
            f'mass="{_f(ROBOT_MASS)}" condim="1" group="{ROBOT_GROUP}" rgba="0.2 0.2 0.2 1"/>',
            f'      <site name="base" pos="0 0 {_f(z)}" group="{ROBOT_GROUP}"/>',
            f'      <camera name="ego" pos="0 0 {_f(camera.mount_height)}" xyaxes="0 -1 0 0 0 1" '
            f'fovy="{_f(camera.fovy)}"/>',
            '    </body>',
            '  </worldbody>',
            '  <actuator>',
            # velocity servos in the robot frame (site transmission): surge, sway, yaw rate
            f'    <velocity name="vx" site="base" gear="1 0 0 0 0 0" kv="{_f(kv_lin)}" forcelimited="true" '
            f'forcerange="{_f(-f_lin)} {_f(f_lin)}"/>',
            f'    <velocity name="vy" site="base" gear="0 1 0 0 0 0" kv="{_f(kv_lin)}" forcelimited="true" '
            f'forcerange="{_f(-f_lin)} {_f(f_lin)}"/>',
            f'    <velocity name="wz" site="base" gear="0 0 0 0 0 1" kv="{_f(kv_yaw)}" forcelimited="true" '
            f'forcerange="{_f(-f_yaw)} {_f(f_yaw)}"/>',
            '  </actuator>',
            '</mujoco>',
            "",
        ])


def _f(v: float) -> str:
    return f"{float(v):.6g}"


def _hsv(hue: float, sat: float, val: float) -> tuple[float, float, float]:
    return colorsys.hsv_to_rgb(hue, sat, val)


def _rgb(rgb) -> str:
    return " ".join(f"{v:.3f}" for v in rgb)


def _random_material(rng: np.random.Generator, name: str, furniture: bool) -> str:
    """A seeded texture + material pair; furniture gets warm wood/fabric hues."""
    builtin = ("checker", "gradient", "flat")[rng.integers(3)]
    mark = ("none", "edge", "cross", "random")[rng.integers(4)]
    hue = rng.uniform(0.03, 0.12) if furniture else rng.uniform(0.0, 1.0)
    rgb1 = _hsv(hue, rng.uniform(0.3, 0.9), rng.uniform(0.35, 0.95))
    rgb2 = _hsv((hue + rng.uniform(0.15, 0.85)) % 1.0, rng.uniform(0.2, 0.9), rng.uniform(0.2, 0.9))
    markrgb = (0.95, 0.95, 0.95) if rng.uniform() < 0.5 else (0.05, 0.05, 0.05)
    repeat = int(rng.integers(1, 4))
    tex = (f'<texture name="{name}" type="2d" builtin="{builtin}" rgb1="{_rgb(rgb1)}" rgb2="{_rgb(rgb2)}" '
           f'mark="{mark}" markrgb="{_rgb(markrgb)}" random="0.03" width="{TEXTURE_PIXELS}" '
           f'height="{TEXTURE_PIXELS}"/>')
    mat = (f'<material name="{name}" texture="{name}" texrepeat="{repeat} {repeat}" '
           'specular="0" shininess="0" reflectance="0"/>')
    return tex + "\n    " + mat
