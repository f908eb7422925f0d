"""World description: YAML schema, validation, footprints and random worlds.

A world is a rectangular room centred on the origin of the world frame
(REP-103: x, y on the floor, z up, floor at z = 0) with a textured floor,
optional perimeter walls, lights, obstacles (robot collisions), flat items
lying on the floor (they are floor: the robot drives over them) and the
robot's start pose. Lengths are metres, angles in the YAML are degrees.

Example (every key except ``size_m`` has a default)::

    name: demo
    size_m: [6.0, 5.0]
    floor: {texture: terrazzo, color: [0.6, 0.55, 0.5], scale_m: 1.0, seed: 1}
    walls: {height_m: 1.0, color: [0.9, 0.9, 0.88], texture: plain}
    lights: [{pos: [0, 0, 2.8], diffuse: 0.7, shadows: true}]
    obstacles:
      - {type: box, pos: [1.5, 0.3], size: [0.4, 0.4, 0.5], yaw_deg: 20}
      - {type: cylinder, pos: [0.5, -1.2], radius: 0.15, height: 0.8}
      - {type: wall, from: [-1, 1.5], to: [1, 1.5], thickness: 0.1, height: 1.0}
      - {type: irregular, pos: [-1.5, -1.0], radius: 0.3, height: 0.5, seed: 4}
    flat_items:
      - {type: sheet, pos: [1.0, -0.4], size: [0.21, 0.297], yaw_deg: 10}
    robot: {start: [-2.0, 0.0, 0.0]}

Keys: ``name`` (letters, digits, ``_.-``), ``description``, ``size_m`` [x, y]
(required), ``floor`` and ``walls`` (a surface; ``walls: false`` for none,
``height_m``), ``ambient`` [0, 1], ``lights`` (``pos``, ``dir``, ``diffuse``,
``specular``, ``shadows``, ``directional``), ``obstacles`` (``type`` box:
``pos``, ``size`` [x, y, z], ``yaw_deg``; cylinder: ``pos``, ``radius``,
``height``; wall: ``from``, ``to``, ``thickness``, ``height``; irregular:
``pos``, ``radius``, ``height``, ``seed`` of the shape), ``flat_items``
(``type`` sheet or mat: ``pos``, ``size`` [x, y], ``yaw_deg``) and
``robot.start`` [x, y, yaw_deg]. Every obstacle and flat item also takes the
surface keys ``texture`` (one of TEXTURES), ``color`` [r, g, b], ``scale_m``
(texture tile side), ``reflectance``, ``specular``, ``shininess`` and ``seed``.
Seeds are integers >= 0. Unknown keys are errors. Footprints (on-floor and
start checks, plots) are convex: an irregular obstacle's is the hull of all its
vertices, as MuJoCo collides with it.
"""

import math
import os
import re
from dataclasses import dataclass, field
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import cv2
import numpy as np
import yaml

TEXTURES = ('plain', 'terrazzo', 'tiles', 'wood', 'print', 'plaster')
OBSTACLE_TYPES = ('box', 'cylinder', 'wall', 'irregular')
FLAT_TYPES = ('sheet', 'mat')
SCENARIOS = ('scenario1', 'scenario2', 'scenario3')
WORLDS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'worlds')

# rosbag2 metadata ``custom_data`` key of the world a simulator bag was recorded in.
BAG_KEY = 'ipt_nav/world'
# Radius of a circle around base_link that holds the whole robot [m].
ROBOT_RADIUS_M = 0.3
_IRREGULAR_VERTICES = 9


class WorldError(ValueError):
    """A world file is unreadable or breaks the schema; the message names the key."""


@dataclass(frozen=True)
class Surface:
    """Appearance of a floor, wall or object (colours RGB in [0, 1])."""

    texture: str = 'plain'
    color: Tuple[float, float, float] = (0.6, 0.6, 0.6)
    scale_m: float = 1.0            # side of one texture tile [m]
    reflectance: float = 0.0        # mirror reflection [0, 1]
    specular: float = 0.2           # specular intensity [0, 1]
    shininess: float = 0.3          # specular sharpness [0, 1]
    seed: int = 0                   # texture random seed


@dataclass(frozen=True)
class Light:
    """A light: spot or directional, at ``pos`` [m] pointing along ``dir``."""

    pos: Tuple[float, float, float]
    dir: Tuple[float, float, float] = (0.0, 0.0, -1.0)
    diffuse: float = 0.6
    specular: float = 0.3
    shadows: bool = False
    directional: bool = False


@dataclass(frozen=True)
class Item:
    """An obstacle or a flat item.

    ``kind`` is one of OBSTACLE_TYPES or FLAT_TYPES. ``pos`` is the footprint
    centre (x, y) [m], ``size`` the full extents (x, y, z) of boxes and flat
    items [m], ``radius``/``height`` describe cylinders and irregular shapes,
    ``start``/``end`` the centre line of walls.
    """

    kind: str
    pos: Tuple[float, float] = (0.0, 0.0)
    size: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_rad: float = 0.0
    radius: float = 0.0
    height: float = 0.0
    start: Tuple[float, float] = (0.0, 0.0)
    end: Tuple[float, float] = (0.0, 0.0)
    thickness: float = 0.0
    seed: int = 0
    surface: Surface = field(default_factory=Surface)

    def footprint(self) -> np.ndarray:
        """Return the (K, 2) convex footprint polygon in the world [m].

        Irregular shapes: the 2-D convex hull of all their vertices, the outline
        of the convex hull MuJoCo collides with.
        """
        if self.kind == 'cylinder':
            a = np.linspace(0.0, 2.0 * math.pi, 24, endpoint=False)
            return np.column_stack((self.pos[0] + self.radius * np.cos(a),
                                    self.pos[1] + self.radius * np.sin(a)))
        if self.kind == 'irregular':
            return convex_hull(irregular_vertices(self)[:, :2])
        if self.kind == 'wall':
            centre, length, yaw = wall_box(self)
            return _rectangle(centre, (length, self.thickness), yaw)
        return _rectangle(self.pos, self.size[:2], self.yaw_rad)


@dataclass(frozen=True)
class World:
    """A validated world (see the module docstring for the YAML layout)."""

    name: str
    size_m: Tuple[float, float]
    floor: Surface
    walls: Optional[Surface]
    wall_height_m: float
    lights: Tuple[Light, ...]
    ambient: float
    obstacles: Tuple[Item, ...]
    flat_items: Tuple[Item, ...]
    start: Tuple[float, float, float]     # x [m], y [m], yaw [rad]
    description: str = ''

    def wall_items(self) -> Tuple[Item, ...]:
        """Perimeter walls as wall obstacles just outside the floor (none if disabled)."""
        if self.walls is None:
            return ()
        hx, hy, t = self.size_m[0] / 2.0, self.size_m[1] / 2.0, 0.1
        corners = ((-hx - t / 2, -hy - t / 2), (hx + t / 2, -hy - t / 2),
                   (hx + t / 2, hy + t / 2), (-hx - t / 2, hy + t / 2))
        return tuple(Item('wall', start=corners[i], end=corners[(i + 1) % 4], thickness=t,
                          height=self.wall_height_m, surface=self.walls) for i in range(4))

    def all_obstacles(self) -> Tuple[Item, ...]:
        """Obstacles followed by the perimeter walls."""
        return self.obstacles + self.wall_items()

    def to_dict(self) -> Dict[str, Any]:
        """Return the YAML mapping of this world (``load`` of it gives it back)."""
        def surf(s: Surface) -> Dict[str, Any]:
            return dict(texture=s.texture, color=list(s.color), scale_m=s.scale_m,
                        reflectance=s.reflectance, specular=s.specular,
                        shininess=s.shininess, seed=s.seed)

        def item(it: Item) -> Dict[str, Any]:
            d: Dict[str, Any] = dict(type=it.kind)
            if it.kind == 'wall':
                d.update({'from': list(it.start), 'to': list(it.end),
                          'thickness': it.thickness, 'height': it.height})
            elif it.kind in ('cylinder', 'irregular'):
                d.update(pos=list(it.pos), radius=it.radius, height=it.height)
                if it.kind == 'irregular':
                    d.update(seed=it.seed, yaw_deg=math.degrees(it.yaw_rad))
            else:
                size = it.size[:2] if it.kind in FLAT_TYPES else it.size
                d.update(pos=list(it.pos), size=list(size), yaw_deg=math.degrees(it.yaw_rad))
            d.update(surf(it.surface))
            return d

        return dict(
            name=self.name, description=self.description, size_m=list(self.size_m),
            floor=surf(self.floor),
            walls=False if self.walls is None else dict(surf(self.walls),
                                                        height_m=self.wall_height_m),
            ambient=self.ambient,
            lights=[dict(pos=list(li.pos), dir=list(li.dir), diffuse=li.diffuse,
                         specular=li.specular, shadows=li.shadows,
                         directional=li.directional) for li in self.lights],
            obstacles=[item(o) for o in self.obstacles],
            flat_items=[item(f) for f in self.flat_items],
            robot=dict(start=[self.start[0], self.start[1], math.degrees(self.start[2])]))


def _rectangle(centre, size, yaw_rad) -> np.ndarray:
    hx, hy = size[0] / 2.0, size[1] / 2.0
    corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return corners @ np.array([[c, s], [-s, c]]) + np.asarray(centre, float)


def wall_box(wall: Item) -> Tuple[Tuple[float, float], float, float]:
    """Return centre (x, y) [m], length [m] (ends overlap by half the thickness) and yaw."""
    (x0, y0), (x1, y1) = wall.start, wall.end
    length = math.hypot(x1 - x0, y1 - y0) + wall.thickness
    return ((x0 + x1) / 2.0, (y0 + y1) / 2.0), length, math.atan2(y1 - y0, x1 - x0)


def convex_hull(xy: np.ndarray) -> np.ndarray:
    """Return the (K, 2) vertices of the convex hull of (N, 2) points, in order."""
    return xy[cv2.convexHull(xy.astype(np.float32), returnPoints=False).ravel()]


def irregular_vertices(item: Item) -> np.ndarray:
    """Vertices (2K, 3) of an irregular prism-like shape in the world [m].

    The first K are the floor ring (z = 0), then K jittered points at varying
    heights up to ``item.height``; the convex hull of all is the obstacle.
    """
    rng = np.random.default_rng(item.seed)
    k = _IRREGULAR_VERTICES
    ang = np.sort(rng.uniform(0.0, 2.0 * math.pi, k)) + item.yaw_rad
    rad = item.radius * rng.uniform(0.55, 1.0, k)
    base = np.column_stack((rad * np.cos(ang), rad * np.sin(ang), np.zeros(k)))
    top = base * np.array([rng.uniform(0.3, 0.9), rng.uniform(0.3, 0.9), 0.0])
    top[:, :2] += rng.uniform(-0.2, 0.2, (k, 2)) * item.radius
    top[:, 2] = item.height * rng.uniform(0.6, 1.0, k)
    return np.vstack((base, top)) + np.array([item.pos[0], item.pos[1], 0.0])


# ---------------------------------------------------------------- validation


class _Reader:
    """Typed access to one YAML mapping that names the offending key in errors."""

    def __init__(self, data: Any, where: str):
        if not isinstance(data, Mapping):
            raise WorldError(f'{where}: expected a mapping, got {type(data).__name__}')
        self.data, self.where, self.used = data, where, set()

    def _path(self, key: str) -> str:
        return f'{self.where}.{key}' if self.where else key

    def get(self, key: str, default: Any = None, required: bool = False) -> Any:
        self.used.add(key)
        if key not in self.data:
            if required:
                raise WorldError(f'{self._path(key)}: missing required key')
            return default
        return self.data[key]

    def number(self, key: str, default: Optional[float] = None, low: float = -math.inf,
               high: float = math.inf, required: bool = False) -> float:
        value = self.get(key, default, required or default is None)
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value):
            raise WorldError(f'{self._path(key)}: expected a number, got {value!r}')
        if not low <= value <= high:
            raise WorldError(f'{self._path(key)}: {value!r} is out of range [{low}, {high}]')
        return float(value)

    def seed(self) -> int:
        value = self.get('seed', 0)
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise WorldError(f"{self._path('seed')}: expected an integer >= 0, got {value!r}")
        return value

    def flag(self, key: str, default: bool) -> bool:
        value = self.get(key, default)
        if not isinstance(value, bool):
            raise WorldError(f'{self._path(key)}: expected true or false, got {value!r}')
        return value

    def vector(self, key: str, n: int, default: Optional[Sequence[float]] = None,
               low: float = -math.inf, high: float = math.inf) -> Tuple[float, ...]:
        value = self.get(key, default, default is None)
        if not isinstance(value, (list, tuple)) or len(value) != n or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                for v in value):
            raise WorldError(f'{self._path(key)}: expected a list of {n} numbers, got {value!r}')
        if not all(low <= v <= high for v in value):
            raise WorldError(f'{self._path(key)}: {value!r} has values outside [{low}, {high}]')
        return tuple(float(v) for v in value)

    def choice(self, key: str, choices: Sequence[str], default: Optional[str] = None) -> str:
        value = self.get(key, default, default is None)
        if value not in choices:
            raise WorldError(f"{self._path(key)}: {value!r} is not one of {', '.join(choices)}")
        return value

    def text(self, key: str, default: str = '') -> str:
        value = self.get(key, default)
        if not isinstance(value, str):
            raise WorldError(f'{self._path(key)}: expected a string, got {value!r}')
        return value

    def identifier(self, key: str, default: str) -> str:
        """Read a name that is safe as a directory name and in the MuJoCo XML."""
        value = self.text(key, default)
        if not re.fullmatch(r'[A-Za-z0-9_][A-Za-z0-9_.-]*', value):
            raise WorldError(f"{self._path(key)}: expected letters, digits, '_', '.' and '-' "
                             f'(it names the output directory of a run), got {value!r}')
        return value

    def items(self, key: str) -> List[Any]:
        value = self.get(key, [])
        if value is None:
            return []
        if not isinstance(value, list):
            raise WorldError(f'{self._path(key)}: expected a list')
        return value

    def done(self) -> None:
        unknown = sorted(set(self.data) - self.used, key=str)
        if unknown:
            raise WorldError(f'{self._path(str(unknown[0]))}: unknown key')


def _surface(r: _Reader, default_texture: str = 'plain',
             default_color: Sequence[float] = (0.6, 0.6, 0.6)) -> Surface:
    return Surface(texture=r.choice('texture', TEXTURES, default_texture),
                   color=r.vector('color', 3, default_color, 0.0, 1.0),
                   scale_m=r.number('scale_m', 1.0, 0.01, 100.0),
                   reflectance=r.number('reflectance', 0.0, 0.0, 1.0),
                   specular=r.number('specular', 0.2, 0.0, 1.0),
                   shininess=r.number('shininess', 0.3, 0.0, 1.0),
                   seed=r.seed())


def _item(data: Any, where: str, kinds: Sequence[str], flat: bool) -> Item:
    r = _Reader(data, where)
    kind = r.choice('type', kinds)
    texture = 'print' if kind in ('box', 'irregular') else 'plain'
    color = (0.95, 0.95, 0.93) if kind == 'sheet' else (0.55, 0.45, 0.35)
    if kind == 'wall':
        it = Item(kind, start=r.vector('from', 2), end=r.vector('to', 2),
                  thickness=r.number('thickness', 0.1, 0.01, 5.0),
                  height=r.number('height', 1.0, 0.05, 10.0),
                  surface=_surface(r, 'plain', (0.85, 0.85, 0.82)))
        if it.start == it.end:
            raise WorldError(f'{where}: from and to are the same point')
    elif kind in ('cylinder', 'irregular'):
        it = Item(kind, pos=r.vector('pos', 2), radius=r.number('radius', None, 0.01, 5.0),
                  height=r.number('height', None, 0.02, 10.0),
                  yaw_rad=math.radians(r.number('yaw_deg', 0.0)), seed=r.seed(),
                  surface=_surface(r, texture, color))
    else:
        default_size = {'sheet': (0.21, 0.297, 0.001), 'mat': (1.0, 0.6, 0.005)}.get(kind)
        it = Item(kind, pos=r.vector('pos', 2),
                  size=r.vector('size', 3 if not flat else 2,
                                None if default_size is None else default_size[:2], 0.0005,
                                50.0),
                  yaw_rad=math.radians(r.number('yaw_deg', 0.0)),
                  surface=_surface(r, {'sheet': 'plain', 'mat': 'tiles'}.get(kind, texture),
                                   color))
        if flat:
            it = Item(kind, pos=it.pos, size=it.size + (default_size[2],), yaw_rad=it.yaw_rad,
                      surface=it.surface)
    r.done()
    return it


def from_dict(data: Any, source: str = 'world') -> World:
    """Validate a parsed world mapping.

    Raises:
        WorldError: naming the first offending key (e.g. ``obstacles[2].radius``).
    """
    try:
        return _from_dict(data)
    except WorldError as exc:
        raise WorldError(f'{source}: {exc}') from None


def _from_dict(data: Any) -> World:
    r = _Reader(data, '')
    size = r.vector('size_m', 2, None, 1.0, 200.0)
    walls_data = r.get('walls', {})
    if walls_data is False:
        walls, wall_h = None, 0.0
    else:
        wr = _Reader(walls_data if walls_data is not True else {}, 'walls')
        wall_h = wr.number('height_m', 1.0, 0.05, 10.0)
        walls = _surface(wr, 'plain', (0.85, 0.85, 0.82))
        wr.done()
    fr = _Reader(r.get('floor', {}), 'floor')
    floor = _surface(fr, 'terrazzo', (0.6, 0.55, 0.5))
    fr.done()
    lights = []
    for i, ld in enumerate(r.items('lights')):
        lr = _Reader(ld, f'lights[{i}]')
        lights.append(Light(pos=lr.vector('pos', 3), dir=lr.vector('dir', 3, (0.0, 0.0, -1.0)),
                            diffuse=lr.number('diffuse', 0.6, 0.0, 2.0),
                            specular=lr.number('specular', 0.3, 0.0, 2.0),
                            shadows=lr.flag('shadows', False),
                            directional=lr.flag('directional', False)))
        if not any(lights[-1].dir):
            raise WorldError(f'lights[{i}].dir: must not be the zero vector')
        lr.done()
    if not lights:
        lights.append(Light(pos=(0.0, 0.0, 3.0), diffuse=0.7))
    obstacles = tuple(_item(o, f'obstacles[{i}]', OBSTACLE_TYPES, False)
                      for i, o in enumerate(r.items('obstacles')))
    flats = tuple(_item(o, f'flat_items[{i}]', FLAT_TYPES, True)
                  for i, o in enumerate(r.items('flat_items')))
    rr = _Reader(r.get('robot', {}), 'robot')
    sx, sy, syaw = rr.vector('start', 3, (0.0, 0.0, 0.0))
    rr.done()
    world = World(name=r.identifier('name', 'world'), description=r.text('description'),
                  size_m=size, floor=floor, walls=walls, wall_height_m=wall_h,
                  lights=tuple(lights), ambient=r.number('ambient', 0.2, 0.0, 1.0),
                  obstacles=obstacles, flat_items=flats, start=(sx, sy, math.radians(syaw)))
    r.done()
    _check_layout(world)
    return world


def _check_layout(world: World) -> None:
    hx, hy = world.size_m[0] / 2.0, world.size_m[1] / 2.0
    groups = (('obstacles', world.obstacles), ('flat_items', world.flat_items))
    for name, items in groups:
        for i, it in enumerate(items):
            if not _on_floor(it, hx, hy):
                raise WorldError(f'{name}[{i}]: lies (partly) outside the floor '
                                 f'[{-hx}, {hx}] x [{-hy}, {hy}] m')
    x, y, _ = world.start
    if abs(x) > hx - ROBOT_RADIUS_M or abs(y) > hy - ROBOT_RADIUS_M:
        raise WorldError(f'robot.start: ({x}, {y}) is closer than {ROBOT_RADIUS_M} m '
                         'to the edge of the floor')
    for i, it in enumerate(world.obstacles):
        if polygon_distance(it.footprint(), (x, y)) < ROBOT_RADIUS_M:
            raise WorldError(f'robot.start: the robot overlaps obstacles[{i}] ({it.kind})')


def _on_floor(item: Item, hx: float, hy: float) -> bool:
    """Whether ``item``'s footprint lies on the floor [-hx, hx] x [-hy, hy] [m]."""
    fp = item.footprint()
    return bool(np.all(np.abs(fp[:, 0]) <= hx + 1e-9) and np.all(np.abs(fp[:, 1]) <= hy + 1e-9))


def polygon_distance(poly: np.ndarray, point: Sequence[float]) -> float:
    """Distance [m] from ``point`` (x, y) to a convex (K, 2) polygon; 0 inside."""
    p = np.asarray(point, float)
    a, b = poly, np.roll(poly, -1, axis=0)
    ab = b - a
    t = np.clip(np.einsum('ij,ij->i', p - a, ab) / np.einsum('ij,ij->i', ab, ab), 0.0, 1.0)
    dist = float(np.min(np.hypot(*(a + t[:, None] * ab - p).T)))
    cross = ab[:, 0] * (p[1] - a[:, 1]) - ab[:, 1] * (p[0] - a[:, 0])
    inside = np.all(cross >= 0) or np.all(cross <= 0)
    return 0.0 if inside else dist


# ---------------------------------------------------------------- loading


def world_path(name_or_path: str) -> str:
    """Resolve a scenario name (``scenario1``) or a file path to a YAML file path."""
    if os.path.exists(name_or_path):
        return name_or_path
    candidate = os.path.join(WORLDS_DIR, name_or_path + '.yaml')
    if os.path.exists(candidate):
        return candidate
    names = sorted(f[:-5] for f in os.listdir(WORLDS_DIR) if f.endswith('.yaml'))
    raise WorldError(f'{name_or_path}: no such world file or bundled world '
                     f"(bundled: {', '.join(names)})")


def load(name_or_path: str) -> World:
    """Load and validate a world file or a bundled world by name.

    Raises:
        WorldError: unreadable file, invalid YAML, or a schema violation (named).
    """
    path = world_path(name_or_path)
    try:
        with open(path, encoding='utf-8') as stream:
            return from_yaml(stream.read(), path)
    except OSError as exc:
        raise WorldError(f'cannot read world file {path}: {exc.strerror}') from None
    except UnicodeDecodeError as exc:
        raise WorldError(f'world file {path} is not UTF-8 text (byte {exc.start})') from None


def from_yaml(text: str, source: str = 'world') -> World:
    """Parse and validate a world from YAML text (``source`` names it in errors).

    Raises:
        WorldError: invalid YAML, or a schema violation (named).
    """
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise WorldError(f'{source} is not valid YAML: {exc}') from None
    return from_dict(data, source)


def to_yaml(world: World) -> str:
    """Return ``world`` as YAML text that :func:`from_yaml` reads back."""
    return yaml.safe_dump(world.to_dict(), sort_keys=False, default_flow_style=None)


def save(world: World, path: str) -> None:
    """Write ``world`` as a YAML file that :func:`load` reads back."""
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(to_yaml(world))


def floor_polygon(item: Item) -> np.ndarray:
    """Return the (K, 2) convex polygon [m] where ``item`` meets the floor.

    Its footprint, but for an irregular shape the hull of its floor ring (its raised
    vertices may overhang it).
    """
    if item.kind != 'irregular':
        return item.footprint()
    return convex_hull(irregular_vertices(item)[:_IRREGULAR_VERTICES, :2])


def outline(world: World, spacing_m: float = 0.01) -> np.ndarray:
    """(K, 2) world points [m] along the floor outline of every obstacle and perimeter wall.

    Along the :func:`floor_polygon` of each, at most ``spacing_m`` apart.
    """
    polygons = [floor_polygon(it) for it in world.all_obstacles()]
    if not polygons:
        return np.zeros((0, 2))
    start = np.concatenate(polygons)
    end = np.concatenate([np.roll(p, -1, axis=0) for p in polygons])
    steps = np.maximum(np.ceil(np.hypot(*(end - start).T) / spacing_m), 1).astype(np.int64)
    edge = np.repeat(np.arange(len(start)), steps)
    t = (np.arange(len(edge)) - np.repeat(np.cumsum(steps) - steps, steps)) / steps[edge]
    return start[edge] + t[:, None] * (end[edge] - start[edge])


# ---------------------------------------------------------------- random worlds


def random_world(seed: int) -> World:
    """Generate a random room with obstacles from ``seed`` (deterministic).

    The robot starts near the west wall facing east; obstacles keep at least
    0.5 m between each other and stay 1 m clear of the start so that there is
    room to manoeuvre; a paper sheet and sometimes a mat lie on the floor. The room
    is saved in whole centimetres; an obstacle whose footprint (with the saved,
    rounded values) leaves that floor is drawn again, so every seed gives a valid
    world and the worlds that were valid before that rule stay as they were.
    """
    rng = np.random.default_rng(seed)
    sx, sy = float(rng.uniform(5.0, 9.0)), float(rng.uniform(4.0, 7.0))
    hx, hy = sx / 2.0, sy / 2.0
    size = [round(sx, 2), round(sy, 2)]
    start = [-hx + 0.7, float(rng.uniform(-0.5, 0.5)) * hy, float(rng.uniform(-20, 20))]

    def colour():
        return [round(float(c), 3) for c in rng.uniform(0.15, 0.9, 3)]

    placed: List[Tuple[np.ndarray, float]] = []      # (centre, radius)
    obstacles: List[Dict[str, Any]] = []
    n_obstacles = int(rng.integers(5, 11))
    for _ in range(400):
        if len(obstacles) >= n_obstacles:
            break
        kind = str(rng.choice(OBSTACLE_TYPES, p=[0.4, 0.25, 0.1, 0.25]))
        r = float(rng.uniform(0.12, 0.35))
        c = np.array([rng.uniform(-hx + r, hx - r), rng.uniform(-hy + r, hy - r)])
        reach = r if kind != 'wall' else 0.6
        if kind == 'wall' and (abs(c[0]) > hx - 0.8 or abs(c[1]) > hy - 0.8):
            continue
        if np.hypot(*(c - start[:2])) < 1.0 + reach or any(
                np.hypot(*(c - pc)) < pr + reach + 0.5 for pc, pr in placed):
            continue
        pos = [round(float(v), 3) for v in c]
        surface = dict(texture=str(rng.choice(('print', 'wood', 'plain', 'tiles'))),
                       color=colour(), seed=int(rng.integers(1 << 16)))
        if kind == 'box':
            obj = dict(type='box', pos=pos, size=[round(1.4 * r, 3), round(1.4 * r, 3),
                                                  round(float(rng.uniform(0.2, 0.9)), 3)],
                       yaw_deg=round(float(rng.uniform(0, 90)), 1))
        elif kind == 'wall':
            a = float(rng.uniform(0, math.pi))
            d = 0.5 * np.array([math.cos(a), math.sin(a)])
            obj = dict(type='wall', **{'from': [round(float(v), 3) for v in c - d],
                                       'to': [round(float(v), 3) for v in c + d]},
                       thickness=0.08, height=0.8)
        else:
            obj = dict(type=kind, pos=pos, radius=round(r, 3),
                       height=round(float(rng.uniform(0.25, 1.0)), 3),
                       seed=int(rng.integers(1 << 16)))
        obj.update(surface)
        if not _on_floor(_item(obj, 'obstacle', OBSTACLE_TYPES, False), *np.divide(size, 2)):
            continue
        placed.append((c, reach))
        obstacles.append(obj)
    flats = [dict(type='sheet', pos=[round(start[0] + 1.0, 3), round(start[1], 3)],
                  yaw_deg=round(float(rng.uniform(0, 90)), 1))]
    if rng.random() < 0.5:
        flats.append(dict(type='mat', pos=[0.0, round(float(rng.uniform(-0.3, 0.3)) * hy, 3)],
                          size=[0.8, 0.5], color=colour(), seed=int(rng.integers(1 << 16))))
    floor_tex = str(rng.choice(('terrazzo', 'tiles', 'wood')))
    grey = float(rng.uniform(0.35, 0.75))
    floor_colour = [round(grey + float(t), 3) for t in rng.uniform(-0.08, 0.08, 3)]
    lights = [dict(pos=[round(float(rng.uniform(-hx, hx) / 2), 2),
                        round(float(rng.uniform(-hy, hy) / 2), 2), 2.8],
                   diffuse=round(float(rng.uniform(0.4, 0.8)), 2), shadows=i == 0)
              for i in range(int(rng.integers(1, 4)))]
    data = dict(name=f'random{seed}', description=f'Random world from seed {seed}.',
                size_m=size,
                floor=dict(texture=floor_tex, color=floor_colour, seed=int(rng.integers(1 << 16)),
                           scale_m=round(float(rng.uniform(0.6, 1.5)), 2),
                           reflectance=round(float(rng.uniform(0.0, 0.15)), 3)),
                walls=dict(texture='plaster', color=[round(float(rng.uniform(0.7, 0.9)), 3)] * 3,
                           seed=int(rng.integers(1 << 16))),
                ambient=round(float(rng.uniform(0.25, 0.4)), 2), lights=lights,
                obstacles=obstacles, flat_items=flats,
                robot=dict(start=[round(v, 3) for v in start]))
    return from_dict(data, f'random world {seed}')


def jittered(world: World, shift_m: float, seed: int) -> World:
    """``world`` with each obstacle that has a ``pos`` moved by up to ``shift_m`` in x and y.

    The shifts are uniform in [-shift_m, shift_m], drawn in obstacle order from
    ``seed``; walls and floor items stay. Closed-loop runs diverge on such small
    changes, so runs over a few jittered copies tell a robust outcome from a
    lucky one. The copy is named ``<name>_j<seed>``.

    Raises:
        WorldError: a shifted obstacle breaks the layout rules.
    """
    data = world.to_dict()
    rng = np.random.default_rng(seed)
    for obstacle in data['obstacles']:
        if 'pos' in obstacle:
            obstacle['pos'] = [p + float(rng.uniform(-shift_m, shift_m)) for p in obstacle['pos']]
    data['name'] = f'{world.name}_j{seed}'
    return from_dict(data, f'{world.name} jittered with seed {seed}')
