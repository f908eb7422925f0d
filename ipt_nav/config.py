"""Typed configuration: the single source of every ipt_nav parameter.

Each field of :class:`Config` carries its default, range, unit and description in
its metadata (see :func:`param`). The ROS node declares its parameters from this
schema, ``config/ipt_nav.yaml`` is tested against it, and the replay and
evaluation tools load parameter files through :mod:`ipt_nav.params`.
Names carry their unit (``_m``, ``_rad``, ``_mm``, ``_px``, ``_s`` ...).
"""

import dataclasses
import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Dict, Mapping, Optional, Sequence, Tuple


NODE_NAME = 'ipt_nav_node'
# Parameters rclpy declares on every node (booleans): accepted in files, ignored by the tools.
ROS_BUILTIN_PARAMETERS = ('use_sim_time', 'start_type_description_service')

DETECTORS = ('sift', 'orb', 'klt')
CLASSIFIER_MODES = ('paper', 'signed', 'adaptive')
STEERING_RULES = ('nearest', 'widest')
IMAGE_TRANSPORTS = ('raw', 'compressed')
# A window counts towards a stall when its command would have moved the camera this many
# times min_baseline_m; the start-up creep must (see Config._check_cross_field).
STALL_TRAVEL_FACTOR = 1.5
# The static-camera test of a pair (``min_flow_fraction``): the share of the predicted floor
# motion that one in 20 features reaches, counting features predicted to move at least
# STATIC_MIN_FLOW_PX, when at least STATIC_MIN_FEATURES of them are (else the odometry is
# trusted). A high percentile: one true floor or obstacle feature in 20 among mirror images
# of far walls, or features of an object that moves with the robot, shows the motion. A turn
# of the camera against the odometry of at most STATIC_MAX_TILT_RAD (a tilting, vibrating
# camera; odometry yaw errors) is fitted and taken out first (geometry.floor_flow_ratio).
# The pipeline applies them; min_flow_fraction's description quotes them.
STATIC_PERCENTILE, STATIC_MIN_FLOW_PX, STATIC_MIN_FEATURES = 95.0, 2.0, 8
STATIC_MAX_TURN_RAD = 0.2      # pairs whose odometry turned more are not tested
STATIC_MAX_TILT_RAD = 0.02     # [rad]; the moving pairs of the bundled bags fit 16 mrad or less
STATIC_ONE_IN = round(100.0 / (100.0 - STATIC_PERCENTILE))  # one in this many reach the share


class ConfigError(ValueError):
    """A parameter is unknown, of the wrong type, out of range or inconsistent."""


def param(default, description: str, low=None, high=None, choices: Sequence[str] = (),
          read_only: bool = False, group: str = 'core'):
    """Declare a config field with its schema.

    Args:
        default: default value (its Python type is the parameter type).
        description: one line, ending with the unit in brackets.
        low, high: inclusive numeric range (ROS FloatingPointRange/IntegerRange).
        choices: allowed strings for string parameters.
        read_only: changing it at run time makes no sense (ROS read_only).
        group: 'core' (pipeline) or 'node' (ROS adapter only).
    """
    meta = dict(description=description, low=low, high=high, choices=tuple(choices),
                read_only=read_only, group=group)
    if isinstance(default, (list, tuple)):
        return field(default_factory=lambda d=tuple(default): d, metadata=meta)
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class Config:
    """Every ipt_nav parameter; defaults: the paper's values (Section 6) but for the additions.

    Those beyond the paper are on by default; ``config/paper.yaml`` switches them back.
    """

    # Camera mount relative to base_link (REP-103: x forward, y left, z up).
    camera_height_m: float = param(0.43, 'Camera optical centre height above the floor [m]',
                                   0.02, 10.0)
    camera_pitch_rad: float = param(
        math.radians(9.0), 'Camera pitch about base_link y, positive looks down [rad]',
        -1.2, 1.5)
    camera_yaw_rad: float = param(0.0, 'Camera yaw about base_link z, positive left [rad]',
                                  -math.pi, math.pi)
    camera_x_m: float = param(0.0, 'Camera position along base_link x [m]', -5.0, 5.0)
    camera_y_m: float = param(0.0, 'Camera position along base_link y [m]', -5.0, 5.0)

    # Intrinsics from the lens and sensor (used when no CameraInfo is available).
    focal_length_mm: float = param(3.72, 'Lens focal length [mm]', 0.1, 200.0)
    pixel_size_um: float = param(4.65, 'Sensor pixel pitch at full resolution [um]',
                                 0.1, 100.0)
    downsample_factor: float = param(
        4.0, 'Full-resolution pixels per delivered pixel (1024x768 -> 256x192 is 4) [-]',
        0.01, 64.0)
    principal_point_x_px: float = param(
        -1.0, 'Principal point column; negative means width/2 [px]', -1.0, 100000.0)
    principal_point_y_px: float = param(
        -1.0, 'Principal point row; negative means height/2 [px]', -1.0, 100000.0)
    distortion_coeffs: Tuple[float, ...] = param(
        (0.0, 0.0, 0.0, 0.0, 0.0),
        'Plumb-bob distortion k1, k2, p1, p2, k3 of the delivered image [-]', -100.0, 100.0)
    use_camera_info: bool = param(
        True, 'Take K, D and size from CameraInfo when it is available [-]')

    # Frame-pair selection.
    min_baseline_m: float = param(
        0.031, 'Minimum camera translation between the two frames of a pair [m]', 0.005, 2.0)
    max_baseline_m: float = param(
        0.1, 'A pair reaches back to the oldest recent keyframe within this baseline; '
        "min_baseline_m pairs consecutive keyframes as the paper does [m]", 0.0, 5.0)
    max_pair_interval_s: float = param(
        3.0, 'Older reference frames are dropped; no pair within it means no parallax [s]',
        0.05, 120.0)
    odom_tolerance_s: float = param(
        0.2, 'Largest gap between an image stamp and the odometry used for it; a frame or '
        'odometry sample at most this much older than the last is late (ignored), an older '
        'one a clock reset once the odometry after it went back too [s]', 0.001, 10.0)
    odom_history_s: float = param(
        2.0, 'Odometry kept for interpolation at the image stamps (replay: as the node kept '
        'it) [s]', 0.1, 60.0, read_only=True)

    yaw_refine_rad: float = param(
        0.02, 'Search range of the correction of the odometry yaw between the two frames, '
        "found from the floor features; 0 trusts odometry as the paper does [rad]", 0.0, 0.5)

    # Features, matching and outlier rejection (Section 3.3).
    detector: str = param('sift', 'Feature detector: sift, orb or klt [-]', choices=DETECTORS)
    min_keypoints: int = param(
        100, 'Frames with fewer features are detected again after contrast equalisation [-]',
        0, 20000)
    contrast_clip_limit: float = param(
        3.0, 'CLAHE clip limit (8x8 tiles) of that equalisation; 0 disables it [-]',
        0.0, 40.0)
    max_features: int = param(800, 'Most features detected per frame [-]', 10, 20000)
    ratio_test: float = param(0.8, "Lowe's ratio for descriptor matching [-]", 0.1, 1.0)
    ransac_threshold_px: float = param(
        1.0, 'Epipolar distance of a fundamental-matrix inlier [px]', 0.05, 50.0)
    ransac_confidence: float = param(0.999, 'RANSAC confidence [-]', 0.5, 0.999999)
    ransac_max_refinements: int = param(
        5, 'Most re-estimations of F from its inliers (paper steps 3-4) [-]', 0, 100)
    min_matches: int = param(
        12, 'Fewest matches for a pair to be processed (>= 8 for F) [-]', 8, 10000)
    klt_window_px: int = param(9, 'KLT search window side [px]', 5, 101)
    klt_levels: int = param(3, 'KLT pyramid levels [-]', 0, 8)
    klt_max_fb_error_px: float = param(
        0.5, 'KLT forward-backward check: tracks that do not return this close are dropped; '
        '0 skips the check (half the tracking time) [px]', 0.0, 50.0)
    klt_quality: float = param(
        0.0003, 'Shi-Tomasi minimum corner quality, relative to the strongest corner of the '
        'frame [-]', 1e-5, 1.0)
    klt_min_distance_px: float = param(5.0, 'Shi-Tomasi minimum corner spacing [px]',
                                       1.0, 100.0)

    # Classification (Sections 3.2, 4.1, 6.2).
    classifier_mode: str = param(
        'paper', 'paper: |D| against the zone beta (eq. 4); signed: the part of D pointing '
        'back along the camera motion, which only points above the floor produce; adaptive: '
        'signed D against its own pixel-noise level and a minimum height [-]',
        choices=CLASSIFIER_MODES)
    track_max_baseline_m: float = param(
        0.0, 'paper mode: the score compared with beta is the length of the floor-projection '
        "shift summed along each feature's chain of SIFT or ORB matches over up to this much "
        'camera travel (a longer chain starts afresh, so below one pair\'s baseline none goes '
        "on; KLT's tracks do not chain); 0: D of the pair alone, as the paper does [m]",
        0.0, 10.0)
    feature_noise_px: float = param(
        0.5, 'adaptive: largest feature-position noise; the per-pair estimate from floor '
        'features is capped at it and replaced by it when there are too few [px]', 0.02, 20.0)
    noise_sigmas: float = param(
        3.0, 'adaptive: signed D above this many standard deviations is obstacle [-]',
        0.5, 20.0)
    min_obstacle_height_m: float = param(
        0.03, 'Lowest point height taken as obstacle by the adaptive rule, and for '
        'triangulated obstacle features in every mode [m]', 0.0, 5.0)
    beta_zone0_mm: float = param(21.0, 'Discrepancy threshold in image zone 0 [mm]',
                                 0.0, 10000.0)
    beta_zone1_mm: float = param(25.0, 'Discrepancy threshold in image zone 1 [mm]',
                                 0.0, 10000.0)
    beta_zone2_mm: float = param(60.0, 'Discrepancy threshold in image zone 2 [mm]',
                                 0.0, 10000.0)
    zone1_top_frac: float = param(
        90.0 / 192.0, 'Top of zone 1 as a fraction of the image height (90/192) [-]',
        0.0, 1.0)
    zone0_top_frac: float = param(
        169.0 / 192.0, 'Top of zone 0 as a fraction of the image height (169/192) [-]',
        0.0, 1.0)
    refine_enabled: bool = param(
        True, 'Leave zone-1 features inside the refinement band unclassified [-]')
    refine_low_mm: float = param(20.0, 'Lower end of the zone-1 refinement band [mm]',
                                 0.0, 10000.0)
    refine_high_mm: float = param(85.0, 'Upper end of the zone-1 refinement band [mm]',
                                  0.0, 10000.0)

    # Edges and obstacle contours (Section 5.1).
    edge_sigma_px: float = param(1.0, 'Sigma of the horizontal Gaussian derivative [px]',
                                 0.3, 10.0)
    edge_low: float = param(40.0, 'Hysteresis low threshold [grey levels]', 0.0, 1000.0)
    edge_high: float = param(50.0, 'Hysteresis high threshold [grey levels]', 0.0, 1000.0)
    window_width_px: int = param(9, 'Width of the obstacle-feature edge window [px]', 1, 101)
    window_height_px: int = param(15, 'Height of the obstacle-feature edge window [px]',
                                  1, 201)
    trace_gap_px: int = param(
        3, 'Rows without edge a downward contour trace may jump [px]', 0, 50)
    triangulate_obstacles: bool = param(
        True, 'Obstacle features triangulated from the two views also count as contact '
        "points, under their 3-D position; false is the paper's contour rule only [-]")
    min_parallax_rad: float = param(
        0.005, 'Smallest angle between the two rays of a triangulated feature [rad]',
        0.0, 0.5)
    min_triangulated_range_m: float = param(
        0.2, 'Triangulated points nearer the camera are mismatches whose rays meet just in '
        'front of the lens, not obstacles [m]', 0.0, 10.0)
    triangulated_confirm_m: float = param(
        0.0, 'A triangulated point counts while in view only where the same feature, matched '
        'in the pair that ended at the older frame, was triangulated there within this '
        'distance of it (a far point whose rays meet by error jumps from pair to pair); the '
        'others are remembered and count once out of view (contact_memory_s). SIFT and ORB; '
        "KLT's tracks do not chain; 0 counts every one [m]", 0.0, 5.0)
    ground_stop_radius_px: int = param(
        2, 'A contour trace stops this close to a ground feature [px]', 0, 50)

    # Occupancy (Sections 5.2, 5.3).
    roi_radius_m: float = param(1.5, 'Radius of the semicircular region of interest [m]',
                                0.1, 20.0)
    sector_deg: float = param(
        5.0, 'Largest angular width of a polar histogram sector: 180 deg is cut into '
        'ceil(180 / sector_deg) equal sectors [deg]', 0.5, 90.0)
    min_contacts_per_sector: int = param(
        1, 'Contact points that make a sector forbidden [-]', 1, 10000)
    min_triangulated_per_sector: int = param(
        2, 'Triangulated obstacle points that make a sector occupied [-]', 1, 10000)
    robot_width_m: float = param(0.38, 'Robot width; narrower free gaps are excluded [m]',
                                 0.0, 10.0)
    robot_length_m: float = param(
        0.455, 'Robot length, base_link midway along it: contacts beside the body, short of '
        'its front, count as ahead only within half the robot width of the line ahead [m]',
        0.0, 10.0)
    obstacle_inflation_m: float = param(
        0.32, 'Clearance kept around contact points when choosing a heading: the half '
        "diagonal of a Pioneer 3DX (0.30 m, swept when turning in place) and a margin; 0 is "
        "the paper's rule [m]", 0.0, 5.0)
    contact_memory_s: float = param(
        10.0, 'Contacts seen during this time are remembered (in odometry) where the camera '
        'does not see the floor now: outside the view or nearer than its bottom row (the newest '
        '20000 at most); 0 forgets at once [s]', 0.0, 600.0)
    floor_end_range_m: float = param(
        1.0, 'Where a textured floor ends nearer than this below a plain image band without '
        "any keypoint up to the horizon, a featureless obstacle stands: a contact point; 0 "
        "is the paper's rule (no such contact) [m]", 0.0, 20.0)
    floor_end_columns: int = param(
        32, 'Vertical image bands in which the floor end is sought [-]', 1, 1000)
    floor_end_min_features: int = param(
        3, 'Ground features a band needs for its floor to count as textured [-]', 1, 1000)
    floor_end_min_run: int = param(
        3, 'Adjacent bands a floor end must span (obstacles are wider than gaps in the floor '
        'texture) [-]', 1, 1000)
    floor_end_margin_px: float = param(
        6.0, 'Keypoints this close above the floor end (on the boundary) do not count as '
        'texture of the obstacle [px]', 0.0, 1000.0)
    floor_end_patch_px: int = param(
        24, 'Rows of the plain patch whose bottom is the obstacle base at a floor end [px]',
        1, 1000)
    floor_end_max_std: float = param(
        6.0, 'Grey-level standard deviation below which that patch is plain (floor texture '
        'is not) [grey levels]', 0.0, 255.0)

    steering_rule: str = param(
        'nearest', "widest: centre of the widest free gap (the paper); nearest: the heading "
        'closest to straight ahead inside a free gap [-]', choices=STEERING_RULES)

    # Velocity command (Section 6.1).
    linear_speed_m_s: float = param(0.04, 'Forward speed while a free gap exists [m/s]',
                                    0.0, 5.0)
    min_speed_fraction: float = param(
        0.3, "Share of the forward speed kept when steering 90 deg off (1: the paper's "
        'constant speed) [-]', 0.0, 1.0)
    steer_gain: float = param(1.0, 'Yaw rate per radian of steering angle [1/s]', 0.0, 50.0)
    max_angular_rad_s: float = param(0.5, 'Yaw-rate limit [rad/s]', 0.0, 10.0)
    min_floor_features: int = param(
        0, 'Ground features needed in the corridor ahead (robot width, ROI) to drive on; '
        'fewer means a featureless obstacle may be there: turn. 0 (the paper) drives on; 3 '
        'avoids plain walls but also stops on glossy, untextured floors [-]', 0, 1000)
    stop_distance_m: float = param(
        0.45, 'An obstacle this close ahead in the robot\'s corridor (from base_link) '
        'stops forward motion: the robot turns in place to its heading [m]', 0.0, 10.0)
    blocked_turn_rad_s: float = param(
        0.3, 'Yaw rate of the turn in place after a stop (blocked or featureless view); '
        "0 stays stopped as in the paper [rad/s]", 0.0, 5.0)
    blocked_turn_rad: float = param(
        1.2, 'Angle turned in place before driving on after a stop [rad]', 0.0, 2 * math.pi)
    min_turn_rad: float = param(
        0.3, 'Smallest turn in place towards a heading when an obstacle is close ahead [rad]',
        0.0, math.pi)
    startup_speed_m_s: float = param(
        0.04, 'Straight forward speed before the first decision, to gain parallax [m/s]',
        0.0, 5.0)
    min_flow_fraction: float = param(
        0.3, 'A pair made driving ahead is taken as a camera that did not move while the '
        'odometry did (wheels slipping against an obstacle, an object ahead moving with the '
        'robot, a frozen camera) when fewer than one in '
        f'{STATIC_ONE_IN} of its matched features below the '
        f'horizon (at least {STATIC_MIN_FEATURES} predicted to move {STATIC_MIN_FLOW_PX:g} px or '
        'more) moved this share of the image motion the odometry predicts for floor points (a '
        f'turn of the camera against the odometry of up to {1000 * STATIC_MAX_TILT_RAD:g} mrad, '
        'a tilting camera, taken out first): it stops and turns '
        'left, and stall_windows such pairs in a row stall; 0 trusts the '
        'odometry [-]',
        0.0, 1.0)
    stall_windows: int = param(
        3, 'Windows of max_pair_interval_s in a row in which the robot was driven ahead but '
        'the camera moved less than min_baseline_m, or turned in place at less than half '
        'the turn rate (or pairs in a row did not move with the odometry, min_flow_fraction); '
        'after this many it stops until a pair shows the camera moving (a blocked robot, '
        'frozen odometry or a frozen camera) [-]', 1, 1000)

    # ---- ROS node only (ipt_nav_node, group='node'; replay and tools ignore these) ----
    watchdog_timeout_s: float = param(
        1.0, 'Zero velocity when the last image, odometry or decision is older than this [s]',
        0.05, 60.0, group='node')
    cmd_rate_hz: float = param(
        10.0, 'Rate at which the current command is re-published on cmd_vel [Hz]',
        1.0, 100.0, read_only=True, group='node')
    image_transport: str = param(
        'raw', 'Camera input: raw (sensor_msgs/Image on camera/image_raw) or compressed '
        '(sensor_msgs/CompressedImage, JPEG or PNG, on camera/image_raw/compressed) [-]',
        choices=IMAGE_TRANSPORTS, read_only=True, group='node')
    use_twist_stamped: bool = param(
        False, 'Publish geometry_msgs/TwistStamped instead of Twist on cmd_vel [-]',
        read_only=True, group='node')
    base_frame_id: str = param(
        'base_link', 'Frame of the occupancy scan and of a TwistStamped command [-]',
        read_only=True, group='node')
    debug_image_enabled: bool = param(
        True, 'Render ~/debug_image (only while it has subscribers) [-]', group='node')
    diagnostics_period_s: float = param(
        1.0, 'Period of the /diagnostics status [s]', 0.1, 60.0, read_only=True,
        group='node')

    def __post_init__(self):
        for f in dataclasses.fields(self):
            check_value(f, getattr(self, f.name))
        self._check_cross_field()

    def _check_cross_field(self):
        rules = (
            (self.edge_low <= self.edge_high, 'edge_low must not exceed edge_high'),
            (self.refine_low_mm <= self.refine_high_mm,
             'refine_low_mm must not exceed refine_high_mm'),
            (self.zone1_top_frac <= self.zone0_top_frac,
             'zone1_top_frac must not exceed zone0_top_frac'),
            (self.window_width_px % 2 == 1 and self.window_height_px % 2 == 1,
             'window_width_px and window_height_px must be odd'),
            (self.klt_window_px % 2 == 1, 'klt_window_px must be odd'),
            (self.min_matches <= self.max_features, 'min_matches must not exceed '
             'max_features: no pair could have that many matches'),
            (len(self.distortion_coeffs) in (4, 5, 8),
             'distortion_coeffs needs 4, 5 or 8 values'),
            (self.startup_speed_m_s == 0.0 or self.startup_speed_m_s * self.max_pair_interval_s
             >= STALL_TRAVEL_FACTOR * self.min_baseline_m,
             f'startup_speed_m_s * max_pair_interval_s must be at least {STALL_TRAVEL_FACTOR:g} '
             'min_baseline_m (or startup_speed_m_s 0): the start-up creep must reach a pair\'s '
             'baseline within the window, else no parallax reads as a stall'),
        )
        for ok, message in rules:
            if not ok:
                raise ConfigError(message)

    def replace(self, **changes) -> 'Config':
        """Return a copy with ``changes`` applied and validated."""
        return from_dict(changes, base=self)

    def to_dict(self) -> Dict[str, Any]:
        """Return ``{name: value}`` with lists for array parameters."""
        return {f.name: plain_value(getattr(self, f.name)) for f in dataclasses.fields(self)}


def fields() -> Tuple[dataclasses.Field, ...]:
    """Return the schema: one dataclass field per parameter, metadata included."""
    return dataclasses.fields(Config)


# The schema by parameter name (read-only).
SCHEMA: Mapping[str, dataclasses.Field] = MappingProxyType({f.name: f for f in fields()})


# Pipeline parameters that only scale the command of a decision: a change (a speed governor)
# applies at once, to a held decision too, and keeps the frames paired so far.
COMMAND_FIELDS = frozenset(('linear_speed_m_s', 'min_speed_fraction', 'steer_gain',
                            'max_angular_rad_s', 'startup_speed_m_s', 'blocked_turn_rad_s'))


def pairing_values(cfg: Config) -> Tuple[Any, ...]:
    """Return the values whose change restarts the pairing, in schema order.

    Those of the pipeline's parameters (group 'core') but the :data:`COMMAND_FIELDS`.
    """
    return tuple(getattr(cfg, f.name) for f in fields()
                 if f.metadata['group'] == 'core' and f.name not in COMMAND_FIELDS)


def plain_value(value):
    """Return a config value as YAML and ROS write it (tuples become lists)."""
    return list(value) if isinstance(value, tuple) else value


def field_type(f: dataclasses.Field) -> type:
    """Return the Python type of schema field ``f`` (tuple for the arrays)."""
    return type(f.default) if f.default is not dataclasses.MISSING else tuple


def check_value(f: dataclasses.Field, value) -> None:
    """Raise ConfigError unless ``value`` (coerced) has the type, range or choice of ``f``."""
    meta = f.metadata
    kind = field_type(f)
    name = f.name
    if kind is tuple:
        if not isinstance(value, tuple) or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            raise ConfigError(f'{name}: expected a list of numbers, got {value!r}')
        values = value
    elif kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(f'{name}: expected true or false, got {value!r}')
        return
    elif kind is str:
        if not isinstance(value, str):
            raise ConfigError(f'{name}: expected a string, got {value!r}')
        if meta['choices'] and value not in meta['choices']:
            raise ConfigError(f"{name}: {value!r} is not one of {', '.join(meta['choices'])}")
        return
    elif kind is int:
        if not isinstance(value, int) or isinstance(value, bool):
            raise ConfigError(f'{name}: expected an integer, got {value!r}')
        values = (value,)
    else:
        if not isinstance(value, float):
            raise ConfigError(f'{name}: expected a number, got {value!r}')
        values = (value,)
    for v in values:
        if not math.isfinite(v):
            raise ConfigError(f'{name}: {v!r} is not finite')
        if meta['low'] is not None and v < meta['low'] or \
                meta['high'] is not None and v > meta['high']:
            raise ConfigError(
                f"{name}: {v!r} is out of range [{meta['low']}, {meta['high']}]")


def coerce_value(f: dataclasses.Field, value):
    """Accept YAML/ROS spellings: ints for floats, lists for arrays."""
    kind = field_type(f)
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if kind is tuple and isinstance(value, (list, tuple)):
        return tuple(float(v) if isinstance(v, int) and not isinstance(v, bool) else v
                     for v in value)
    return value


def from_dict(values: Mapping[str, Any], base: Optional[Config] = None) -> Config:
    """Build a validated :class:`Config` from ``values`` over ``base`` (or the defaults).

    Raises:
        ConfigError: naming the first unknown, mistyped or out-of-range key.
    """
    unknown = sorted(set(values) - set(SCHEMA))
    if unknown:
        raise ConfigError(f'unknown parameter {unknown[0]!r}')
    changes = {k: coerce_value(SCHEMA[k], v) for k, v in values.items()}
    return dataclasses.replace(base or Config(), **changes)
