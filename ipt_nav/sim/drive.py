"""Closed-loop runs: the simulated robot driven by the ipt_nav pipeline.

The in-process loop renders a frame, gives it with the odometry pose to
:class:`ipt_nav.pipeline.Pipeline` and applies the returned command until the
next frame (processing time does not advance simulated time). The run report
has ``collisions`` (contact events between the robot and an obstacle or
wall), ``distance_m`` (true path length), ``stopped_s`` (time with a
commanded forward speed of zero), ``duration_s``, ``interrupted`` (Ctrl-C) and
more; it is written to
``DIR/report.json`` with a top-view trajectory plot ``DIR/trajectory.png``
and a strip of debug frames ``DIR/frames.png``.
"""

import json
import math
import os
from collections import Counter
from typing import Callable, Dict, List, Optional

import numpy as np

from ipt_nav.config import Config
from ipt_nav.draw import debug_image, write_image
from ipt_nav.pipeline import Frame, Pipeline
from ipt_nav.replay import keeps_debug
from ipt_nav.sim.model import SimOptions, Simulator, sim_intrinsics
from ipt_nav.sim.render import CameraRenderer
from ipt_nav.sim.world import World

STRIP_FRAMES = 8


class RunLog:
    """Trajectory, commands, statuses and debug frames collected during a run."""

    def __init__(self, sim: Simulator):
        self.true_xy: List[tuple] = []
        self.odom_xy: List[tuple] = []
        self.collision_xy: List[tuple] = []
        self.statuses: Counter = Counter()
        self.process_ms: List[float] = []
        self.debug: List[np.ndarray] = []
        self.stopped_s = 0.0
        self.distance_m = 0.0
        self.pairs = 0
        self._last = sim.true_pose()

    def add_result(self, res, image: np.ndarray, debug_every: int) -> None:
        """Count a pipeline result; keep debug images as :func:`keeps_debug` says."""
        self.statuses[res.status] += 1
        if res.processed:
            self.pairs += 1
            self.process_ms.append(res.process_ms)
            if keeps_debug(self.pairs, debug_every):
                self.debug.append(debug_image(res, image))

    def add_motion(self, sim: Simulator, linear_m_s: float, dt_s: float,
                   new_collision: bool) -> None:
        """Account for ``dt_s`` of motion under a forward-speed command of ``linear_m_s``."""
        if abs(linear_m_s) < 1e-3:
            self.stopped_s += dt_s
        pose = sim.true_pose()
        self.distance_m += math.hypot(pose[0] - self._last[0], pose[1] - self._last[1])
        self._last = pose
        self.true_xy.append(pose[:2])
        self.odom_xy.append(tuple(sim.odom[:2]))
        if new_collision:
            self.collision_xy.append(pose[:2])

    def report(self, world: World, sim: Simulator, cfg: Config,
               interrupted: bool = False) -> Dict:
        """Return the run report, as the module docstring describes it."""
        x, y, yaw = sim.true_pose()
        ox, oy, _ = sim.odom
        possible = cfg.linear_speed_m_s * sim.time_s
        return dict(
            world=world.name, collisions=sim.collisions,
            collision_s=round(sim.collision_s, 3), distance_m=round(self.distance_m, 3),
            stopped_s=round(self.stopped_s, 3), duration_s=round(sim.time_s, 3),
            exploration_ratio=round(self.distance_m / possible, 3) if possible > 0 else 0.0,
            frames=sum(self.statuses.values()), pairs=self.pairs,
            statuses=dict(self.statuses),
            mean_process_ms=round(float(np.mean(self.process_ms)), 1)
            if self.process_ms else None,
            final_pose=[round(x, 3), round(y, 3), round(yaw, 3)],
            odom_error_m=round(math.hypot(ox - x, oy - y), 3),
            camera_rate_hz=sim.options.camera_rate_hz,
            render_factor=sim.options.render_factor, interrupted=interrupted)


def drive_inprocess(world: World, duration_s: float, cfg: Config = Config(),
                    options: SimOptions = SimOptions(), out_dir: Optional[str] = None,
                    debug_every: int = 10,
                    progress: Optional[Callable[[float, Dict], None]] = None) -> Dict:
    """Run the pipeline in the loop for ``duration_s`` of simulated time.

    Args:
        world: the world to drive in.
        duration_s: simulated time [s], rounded to whole physics steps (at least one).
        cfg: pipeline configuration (also the camera mount of the simulator).
        options: simulator settings (camera rate, render resolution, noise seed).
        out_dir: where report.json, trajectory.png and frames.png go (None: nowhere).
        debug_every: keep the debug image of every n-th processed pair (0: none).
        progress: called with (simulated time [s], partial report) after each frame.
    Returns:
        the report dictionary.
    Raises:
        KeyboardInterrupt: Ctrl-C, after writing the outputs of the run so far
            (``interrupted`` true in the report).
    """
    sim = Simulator(world, cfg, options)
    pipe = Pipeline(cfg, sim_intrinsics(cfg, options))
    steps_per_frame = 1.0 / (options.camera_rate_hz * options.timestep_s)
    end_step = max(1, int(round(duration_s / options.timestep_s)))
    log = RunLog(sim)
    n_frames = step = 0
    interrupted = False
    with CameraRenderer(sim) as camera:
        try:
            while step < end_step:
                frame = camera.render(ground_truth=False)
                res = pipe.process(Frame(frame.bgr, frame.stamp_ns, sim.odom))
                log.add_result(res, frame.bgr, debug_every)
                cmd = res.command
                v, w = (0.0, 0.0) if cmd.stop else (cmd.linear_m_s, cmd.angular_rad_s)
                sim.set_command(v, w)
                collisions, t_before = sim.collisions, sim.time_s
                n_frames += 1
                # The next frame's step: at least one step on, never past the end.
                next_step = min(end_step, max(step + 1, int(round(n_frames * steps_per_frame))))
                sim.step((next_step - step) * options.timestep_s)
                step = next_step
                log.add_motion(sim, v, sim.time_s - t_before, sim.collisions > collisions)
                if progress:
                    progress(sim.time_s, log.report(world, sim, cfg))
        except KeyboardInterrupt:       # Ctrl-C: the outputs of the run so far, then stop
            interrupted = True
    report = log.report(world, sim, cfg, interrupted)
    if out_dir:
        write_outputs(out_dir, world, report, log)
    if interrupted:
        raise KeyboardInterrupt
    return report


def write_outputs(out_dir: str, world: World, report: Dict, log: RunLog) -> None:
    """Write report.json, trajectory.png and frames.png into ``out_dir``.

    frames.png is removed without debug frames, so that none of an earlier run stays.
    """
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, 'report.json'), 'w', encoding='utf-8') as stream:
        json.dump(report, stream, indent=2)
    plot_trajectory(os.path.join(out_dir, 'trajectory.png'), world, log, report)
    strip = os.path.join(out_dir, 'frames.png')
    if log.debug:
        write_image(strip, frame_strip(log.debug))
    elif os.path.exists(strip):
        os.remove(strip)


def frame_strip(images: List[np.ndarray], columns: int = 2) -> np.ndarray:
    """Tile up to STRIP_FRAMES evenly chosen images (same shape) into a grid."""
    pick = np.unique(np.linspace(0, len(images) - 1, min(STRIP_FRAMES, len(images))).astype(int))
    tiles = [images[i] for i in pick]
    tiles += [np.zeros_like(tiles[0])] * (-len(tiles) % columns)
    rows = [np.hstack(tiles[i:i + columns]) for i in range(0, len(tiles), columns)]
    return np.vstack(rows)


def plot_trajectory(path: str, world: World, log: RunLog, report: Dict) -> None:
    """Top view of the world map with the true and odometry trajectories (like Fig. 16)."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    from matplotlib.patches import Polygon, Rectangle

    sx, sy = world.size_m
    fig, ax = plt.subplots(figsize=(max(4.0, min(12.0, sx * 0.9)), max(3.0, min(9.0, sy * 0.9))))
    ax.add_patch(Rectangle((-sx / 2, -sy / 2), sx, sy, fill=False, color='k', lw=1.5))
    for item in world.flat_items:
        ax.add_patch(Polygon(item.footprint(), closed=True, fc='#e8e0a0', ec='#b0a060',
                             lw=0.5, label=None))
    for item in world.all_obstacles():
        ax.add_patch(Polygon(item.footprint(), closed=True, fc='0.45', ec='k', lw=0.5))
    if log.true_xy:
        t = np.array([world.start[:2]] + log.true_xy)
        o = np.array([world.start[:2]] + log.odom_xy)
        ax.plot(t[:, 0], t[:, 1], '-', color='tab:blue', lw=1.5, label='true path')
        ax.plot(o[:, 0], o[:, 1], '--', color='tab:orange', lw=1.0, label='odometry')
        ax.plot(t[-1, 0], t[-1, 1], 'o', color='tab:blue', ms=5)
    x0, y0, yaw0 = world.start
    ax.arrow(x0, y0, 0.3 * math.cos(yaw0), 0.3 * math.sin(yaw0), width=0.03, color='tab:green',
             length_includes_head=True, label='start')
    if log.collision_xy:
        c = np.array(log.collision_xy)
        ax.plot(c[:, 0], c[:, 1], 'x', color='red', ms=8, mew=2, label='collision')
    ax.set_xlim(-sx / 2 - 0.2, sx / 2 + 0.2)
    ax.set_ylim(-sy / 2 - 0.2, sy / 2 + 0.2)
    ax.set_aspect('equal')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_title(f"{world.name}: {report['distance_m']:.2f} m in {report['duration_s']:.0f} s, "
                 f"{report['collisions']} collisions, stopped {report['stopped_s']:.0f} s",
                 fontsize=9)
    ax.legend(loc='upper right', fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


TABLE_KEYS = ('world', 'collisions', 'distance_m', 'exploration_ratio', 'stopped_s',
              'duration_s', 'pairs', 'mean_process_ms', 'odom_error_m')


def batch(worlds: List[World], duration_s: float, cfg: Config, options: SimOptions,
          out_dir: str, progress: Optional[Callable[[str, Dict], None]] = None) -> List[Dict]:
    """Run :func:`drive_inprocess` in each world; write per-run outputs and a table.

    Writes ``out_dir/<world name>/`` for each run, ``out_dir/runs.csv``,
    ``out_dir/table.md`` (one row per run and a total row) and
    ``out_dir/summary.json``.

    Returns:
        the reports, in the order of ``worlds``.
    Raises:
        KeyboardInterrupt: Ctrl-C, after writing the tables of the runs finished
            before it (``interrupted`` true in the summary's total); the run it
            stopped has its own report so far.
    """
    reports = []
    try:
        for w in worlds:
            reports.append(drive_inprocess(w, duration_s, cfg, options,
                                           out_dir=os.path.join(out_dir, w.name)))
            if progress:
                progress(w.name, reports[-1])
    except KeyboardInterrupt:
        _write_tables(reports, duration_s, out_dir, interrupted=True)
        raise
    _write_tables(reports, duration_s, out_dir, interrupted=False)
    return reports


def _write_tables(reports: List[Dict], duration_s: float, out_dir: str,
                  interrupted: bool) -> None:
    """Write runs.csv, table.md and summary.json of a batch's finished runs."""
    os.makedirs(out_dir, exist_ok=True)
    rows = [[r[k] for k in TABLE_KEYS] for r in reports]
    with open(os.path.join(out_dir, 'runs.csv'), 'w', encoding='utf-8') as stream:
        stream.write(','.join(TABLE_KEYS) + '\n')
        stream.writelines(','.join(str(v) for v in row) + '\n' for row in rows)
    total = dict(runs=len(reports), collisions=sum(r['collisions'] for r in reports),
                 runs_with_collisions=sum(r['collisions'] > 0 for r in reports),
                 distance_m=round(sum(r['distance_m'] for r in reports), 2),
                 mean_exploration_ratio=round(float(np.mean(
                     [r['exploration_ratio'] for r in reports])), 3) if reports else 0.0,
                 interrupted=interrupted)
    with open(os.path.join(out_dir, 'table.md'), 'w', encoding='utf-8') as stream:
        stream.write('| ' + ' | '.join(TABLE_KEYS) + ' |\n')
        stream.write('|' + '---|' * len(TABLE_KEYS) + '\n')
        stream.writelines('| ' + ' | '.join(str(v) for v in row) + ' |\n' for row in rows)
        stream.write(f"\n{total['runs']} runs of {duration_s:g} s: {total['collisions']} "
                     f"collisions in {total['runs_with_collisions']} runs, "
                     f"{total['distance_m']} m in all, mean exploration ratio "
                     f"{total['mean_exploration_ratio']}"
                     f"{' (interrupted: the runs finished before Ctrl-C)' if interrupted else ''}"
                     "\n")
    with open(os.path.join(out_dir, 'summary.json'), 'w', encoding='utf-8') as stream:
        json.dump(dict(total=total, runs=reports), stream, indent=2)
