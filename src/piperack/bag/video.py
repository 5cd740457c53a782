"""A video of a recorded run: the sagittal plane beside theta and the force, at real speed.

Each frame (matplotlib, drawn once and updated): left, the pipes, the rover body and wheels, the arm's
joint chain and the pipe's force on the probe as an arrow (``/plant/truth`` ``probe_force_z_N`` along
the probe's z axis, 2 cm per newton as in the 3D scene), placed from ``/joint_states`` and
``/rover/odom`` by piperack.viz.sagittal; right, theta of ``/plant/truth`` and the measured and desired
force of ``/arm/status`` with a cursor at the frame's time; the scenario and the sim time on top.
Frame k shows the newest samples at t_start + k / fps (piperack.viz.sagittal.frame_times), so the video
lasts as long as the run.  Encoded as H.264 MP4 with PyAV (``av``, its own FFmpeg: no system encoder
needed), else as an animated GIF with Pillow; written to a temporary name and renamed once complete.
:func:`write_still` writes one such frame as a PNG: by default the middle of the highest desired-force
plateau, the probe pressing hardest on pipe 2 (the README's picture, ``piperack analyze BAG --png DIR``).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from piperack.bag.analyze import ARM, TRUTH, BagData, read_bag
from piperack.core.params import load_description
from piperack.viz import scene
from piperack.viz.sagittal import frame_times, sagittal_pose, sample_index

FPS = 25.0
SIZE_IN, DPI = (9.6, 5.4), 100   # 960 x 540 pixels: even sides, as H.264's 4:2:0 needs


def _encoder_available() -> bool:
    try:
        import av
    except ImportError:
        return False
    return 'libx264' in av.codecs_available


def write_video(bag_dir: str | Path, out_dir: str | Path, fps: float = FPS, data: BagData | None = None) -> Path:
    """``out_dir``/run.mp4 (run.gif without an H.264 encoder) of the bag; returns its path.

    ValueError (nothing written) when the bag lacks what a frame needs."""
    data = read_bag(bag_dir) if data is None else data
    check_drawable(data, bag_dir)
    times = frame_times(float(data.joint_t[0]), float(data.joint_t[-1]), fps)
    frames = _Frames(data, times, _title(data, bag_dir))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / ('run.mp4' if _encoder_available() else 'run.gif')
    partial = path.with_name(f'.{path.name}.partial{path.suffix}')
    try:
        (_write_mp4 if path.suffix == '.mp4' else _write_gif)(frames, partial, fps)
        partial.rename(path)
    finally:
        partial.unlink(missing_ok=True)
    return path


def pressing_time(data: BagData, bag_dir: str | Path) -> float:
    """The middle of the last stretch of ``/arm/status`` at its highest desired force (the probe pressing
    hardest); ValueError naming ``bag_dir`` when the run never asks for a force."""
    arm = data.series.get(ARM) or {}
    f_des = np.asarray(arm.get('f_des_N', ()), dtype=float)
    if not f_des.size or f_des.max() <= 0.0:
        raise ValueError(f'{bag_dir}: no desired force in {ARM}: the probe never presses')
    top = np.flatnonzero(f_des >= f_des.max() - 1e-6)
    breaks = np.flatnonzero(np.diff(top) > 1)
    first = top[breaks[-1] + 1] if breaks.size else top[0]
    return float(0.5 * (arm['t'][first] + arm['t'][top[-1]]))


def write_still(bag_dir: str | Path, path: str | Path, t: float | None = None, data: BagData | None = None) -> Path:
    """One frame of the video at sim time ``t`` (default :func:`pressing_time`) as the PNG ``path``.

    ValueError (nothing written) when the bag lacks what a frame needs."""
    from PIL import Image
    data = read_bag(bag_dir) if data is None else data
    check_drawable(data, bag_dir)
    at = pressing_time(data, bag_dir) if t is None else t
    frames = _Frames(data, np.array([at]), _title(data, bag_dir))
    image = Image.fromarray(frames.frame(0))
    frames.close()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    image.save(path, format='PNG', optimize=True)
    return path


def _title(data: BagData, bag_dir: str | Path) -> str:
    return str(data.custom.get('scenario') or Path(bag_dir).name)


def check_drawable(data: BagData, bag_dir: str | Path) -> None:
    """ValueError naming ``bag_dir`` when its bag lacks what a frame needs."""
    if not data.joint_t.size:
        raise ValueError(f'{bag_dir}: no /joint_states messages: the arm cannot be drawn')
    if not data.odom_t.size:
        raise ValueError(f'{bag_dir}: no /rover/odom messages: the rover cannot be placed')
    truth, arm = data.series.get(TRUTH) or {}, data.series.get(ARM) or {}
    for series, name, fields in ((truth, TRUTH, ('t', 'theta', 'probe_force_z_N')),
                                 (arm, ARM, ('t', 'f_meas_N', 'f_des_N'))):
        missing = [f for f in fields if f not in series]
        if missing:
            raise ValueError(f'{bag_dir}: {name} lacks the fields {missing} a frame shows')


class _Frames:
    """The frames of a run as RGB arrays, one figure redrawn."""

    def __init__(self, data: BagData, times: np.ndarray, title: str) -> None:
        import matplotlib
        matplotlib.use('Agg')
        import matplotlib.pyplot as plt
        from matplotlib.patches import Circle, Polygon

        from piperack import resources
        from piperack.core import model as rm
        self.times, self.title = times, title
        model = rm.load_robot_model()
        mdata = rm.create_data(model)
        description = load_description(resources.config_path('robot.yaml'))
        index = [data.joint_names.index(n) for n in model.joint_names]
        joints = data.joint_positions[sample_index(data.joint_t, times)][:, index]
        poses = data.odom_pose[sample_index(data.odom_t, times)]
        self.poses = [sagittal_pose(model, mdata, description.robot.rover, q, p) for q, p in zip(joints, poses)]
        truth, arm = data.series[TRUTH], data.series[ARM]
        self.force = truth['probe_force_z_N'][sample_index(truth['t'], times)]

        self.fig = fig = plt.figure(figsize=SIZE_IN, dpi=DPI)
        grid = fig.add_gridspec(2, 2, width_ratios=(1.25, 1.0))
        ax = fig.add_subplot(grid[:, 0])
        rack = description.rack
        for pipe in (rack.support, rack.inspected):
            ax.add_patch(Circle(pipe.center, pipe.radius, color='0.75', zorder=0))
        points = np.vstack([np.vstack([p.arm, p.body]) for p in self.poses]
                           + [np.array([p.center for p in (rack.support, rack.inspected)])])
        lo = points.min(axis=0) - 0.2
        hi = points.max(axis=0) + 0.2
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect('equal')
        ax.set_xlabel('y of W [m]')
        ax.set_ylabel('z of W [m]')
        self.body = ax.add_patch(Polygon(self.poses[0].body, closed=True, color='0.3'))
        wheel_r = description.robot.rover.wheel_radius
        self.wheels = [ax.add_patch(Circle(c, wheel_r, color='0.1')) for c in self.poses[0].wheels]
        self.arm_line, = ax.plot([], [], '.-', color='tab:orange', lw=2.5, ms=4)
        self.arrow = ax.quiver([0.0], [0.0], [0.0], [0.0], angles='xy', scale_units='xy', scale=1.0,
                               color='tab:red', width=0.008, zorder=5)
        a1, a2 = fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[1, 1])
        a1.plot(truth['t'], truth['theta'], color='tab:blue', lw=1)
        a1.set_ylabel('θ [rad]')
        a2.plot(arm['t'], arm['f_meas_N'], color='tab:red', lw=1, label='measured')
        a2.plot(arm['t'], arm['f_des_N'], '--', color='k', lw=1, label='reference')
        a2.set_ylabel('force [N]')
        a2.set_xlabel('t [s]')
        a2.legend(fontsize=8, loc='upper left')
        self.cursors = [a.axvline(times[0], color='0.4', lw=0.8) for a in (a1, a2)]
        self.label = fig.suptitle('')
        fig.tight_layout()

    def __len__(self) -> int:
        return len(self.times)

    def frame(self, k: int) -> np.ndarray:
        p = self.poses[k]
        self.body.set_xy(p.body)
        for circle, centre in zip(self.wheels, p.wheels):
            circle.center = tuple(centre)
        self.arm_line.set_data(p.arm[:, 0], p.arm[:, 1])
        force = scene.FORCE_SCALE_M_PER_N * self.force[k] * p.probe_axis
        self.arrow.set_offsets(p.arm[-1:])
        self.arrow.set_UVC([force[0]], [force[1]])
        for c in self.cursors:
            c.set_xdata([self.times[k], self.times[k]])
        self.label.set_text(f'{self.title}    t = {self.times[k]:6.2f} s    '
                            f'pipe force on the probe {abs(self.force[k]):4.1f} N')
        self.fig.canvas.draw()
        return np.asarray(self.fig.canvas.buffer_rgba())[:, :, :3].copy()

    def close(self) -> None:
        import matplotlib.pyplot as plt
        plt.close(self.fig)


def _write_mp4(frames: _Frames, path: Path, fps: float) -> None:
    from fractions import Fraction

    import av
    with av.open(str(path), mode='w', format='mp4') as container:
        stream = container.add_stream('libx264', rate=Fraction(fps).limit_denominator(1000))
        first = frames.frame(0)
        stream.height, stream.width = first.shape[:2]
        stream.pix_fmt = 'yuv420p'
        for k in range(len(frames)):
            image = first if k == 0 else frames.frame(k)
            container.mux(stream.encode(av.VideoFrame.from_ndarray(image, format='rgb24')))
        container.mux(stream.encode())
    frames.close()


def _write_gif(frames: _Frames, path: Path, fps: float) -> None:
    from PIL import Image
    images = [Image.fromarray(frames.frame(k)) for k in range(len(frames))]
    frames.close()
    images[0].save(path, format='GIF', save_all=True, append_images=images[1:], duration=round(1000.0 / fps),
                   loop=0)
