"""Headless rendering of dog roll-outs: a before/after image strip like Fig. 3 (PNG) and an MP4.

pybullet DIRECT mode with ``getCameraImage(..., renderer=ER_TINY_RENDERER)`` (CPU, no GUI, no GL); the camera
looks at the gap from the side (from -y), so forward progress is left to right.  MP4 through imageio +
imageio-ffmpeg (which ships its own ffmpeg binary).

Functions:

* ``render_dog_strip(theta_before, theta_after, path)`` -- two rows of snapshots at the same times;
* ``render_dog_video(theta, path)`` -- the whole 2 s roll-out at 30 frames per second;
* ``render_strip(task, theta, path)`` / ``render_video(task, theta, path)`` -- one roll-out;
* ``movement_pictures(task, thetas, stem, video)`` -- the dog task's ``render`` hook, which ``pi2 report``
  calls.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pi2_sim import dog_scene as D
from pi2_sim.dog import DogTask

__all__ = [
    "STRIP_TIMES",
    "render_dog_frames",
    "render_dog_strip",
    "render_dog_video",
    "render_strip",
    "render_video",
]

#: Snapshot times [s] of the strip: stand, crouch, push, flight, landing, settled.
STRIP_TIMES = (0.0, 0.30, 0.42, 0.55, 0.75, 2.0)


def _camera(p, width: int, height: int, target_x: float = 0.7):
    # framed from the start (x = -0.3 m) to past the goal (x = 1.7 m): learned jumps land near the goal
    view = p.computeViewMatrixFromYawPitchRoll(
        cameraTargetPosition=[target_x, 0.0, 0.12],
        distance=2.3,
        yaw=0.0,
        pitch=-6.0,
        roll=0.0,
        upAxisIndex=2,
    )
    proj = p.computeProjectionMatrixFOV(fov=50.0, aspect=width / height, nearVal=0.05, farVal=10.0)
    return view, proj


def _grab(sim: D.DogSim, width: int, height: int) -> np.ndarray:
    p = sim._p
    view, proj = _camera(p, width, height)
    _, _, rgba, _, _ = p.getCameraImage(
        width,
        height,
        viewMatrix=view,
        projectionMatrix=proj,
        renderer=p.ER_TINY_RENDERER,
        lightDirection=[0.4, -1.0, 1.0],
        shadow=0,
        physicsClientId=sim.cid,
    )
    return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()


def render_dog_frames(
    theta: np.ndarray,
    times: Sequence[float] | None = None,
    every: int | None = None,
    width: int = 320,
    height: int = 240,
    task: DogTask | None = None,
) -> tuple[list[np.ndarray], dict[str, float]]:
    """Run the noiseless roll-out of ``theta`` (12, n_bases) and grab frames.

    Args:
        times: grab at these times [s] (nearest control step; 0 = the start state), or
        every: grab every ``every`` control steps (and the start).
    Returns:
        (frames as (height, width, 3) uint8, the roll-out's measurements).
    """
    own = task is None
    task = DogTask() if own else task
    try:
        theta = task.check_parameters(theta)
        steps: set[int] = set()
        if times is not None:
            steps = {max(0, round(t * D.SIM_HZ) - 1) for t in times if t > 0}
        grabbed: dict[int, np.ndarray] = {}

        def cb(i: int, sim: D.DogSim) -> None:
            if i in steps or (every is not None and (i + 1) % every == 0):
                grabbed[i] = _grab(sim, width, height)

        task.sim.reset()
        first = _grab(task.sim, width, height)
        states = task.simulate(theta, frame_callback=cb)
        meas = task.cost(states).measurements
        frames = [first] if (times is None or 0.0 in times) else []
        frames += [grabbed[i] for i in sorted(grabbed)]
        return frames, meas
    finally:
        if own:
            task.close()


def _strip_figure(rows, labels, times, path: str | Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(rows), len(times), figsize=(2.6 * len(times), 2.3 * len(rows) + 0.3))
    axes = np.atleast_2d(axes)
    for r, ((frames, meas), label) in enumerate(zip(rows, labels, strict=True)):
        for c, (frame, t) in enumerate(zip(frames, times, strict=True)):
            ax = axes[r, c]
            ax.imshow(frame)
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(f"t = {t:.2f} s", fontsize=8)
        if meas["across"]:
            across = "whole body beyond the gap"
        elif meas.get("beyond"):
            across = "beyond the gap, fallen over"
        elif not meas.get("upright", 1.0):
            across = "fallen over"
        elif meas.get("hind_x", 0.0) > D.FAR_EDGE_X:
            across = "all feet across, rear legs over the edge"
        elif D.NEAR_EDGE_X < meas.get("hind_x", 0.0) < D.FAR_EDGE_X:
            across = "hind feet caught on the far wall"
        else:
            across = "body straddles the gap"
        axes[r, 0].set_ylabel(f"{label}\nnose x = {meas['nose_x']:.2f} m\n{across}", fontsize=8)
    title = f"A1 jumping a {D.GAP_M * 100:.0f} cm gap (far edge at x = {D.FAR_EDGE_X:.2f} m)"
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def render_dog_strip(
    theta_before: np.ndarray,
    theta_after: np.ndarray,
    path: str | Path,
    times: Sequence[float] = STRIP_TIMES,
    labels: tuple[str, str] = ("before learning", "after learning"),
    task: DogTask | None = None,
) -> Path:
    """Two rows of snapshots (before / after) at ``times``, like the paper's Fig. 3; writes a PNG."""
    own = task is None
    task = DogTask() if own else task
    try:
        rows = [render_dog_frames(th, times=times, task=task) for th in (theta_before, theta_after)]
    finally:
        if own:
            task.close()
    return _strip_figure(rows, labels, times, path)


def render_strip(
    task: DogTask | None, theta: np.ndarray, path: str | Path, times: Sequence[float] = STRIP_TIMES
) -> Path:
    """One row of snapshots of ``theta``'s roll-out (the form ``pi2 report`` calls: task, theta, path)."""
    own = task is None
    task = DogTask() if own else task
    try:
        rows = [render_dog_frames(theta, times=times, task=task)]
    finally:
        if own:
            task.close()
    return _strip_figure(rows, ("roll-out",), times, path)


def render_dog_video(
    theta: np.ndarray,
    path: str | Path,
    fps: int = 30,
    width: int = 320,
    height: int = 240,
    task: DogTask | None = None,
) -> Path:
    """The noiseless 2 s roll-out of ``theta`` as an MP4 (or GIF, by the suffix of ``path``)."""
    import imageio.v2 as imageio

    every = max(1, round(D.SIM_HZ / fps))
    frames, _ = render_dog_frames(theta, every=every, width=width, height=height, task=task)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".gif":
        imageio.mimsave(path, frames, duration=1.0 / fps)
    else:
        with imageio.get_writer(path, fps=fps, codec="libx264", macro_block_size=8) as w:
            for f in frames:
                w.append_data(f)
    return path


def render_video(task: DogTask | None, theta: np.ndarray, path: str | Path) -> Path:
    """``render_dog_video`` in the form ``pi2 report`` calls (task, theta, path)."""
    return render_dog_video(theta, path, task=task)


def movement_pictures(task: DogTask, thetas: dict[str, np.ndarray], stem: Path,
                      video: bool = False) -> list[Path]:
    """The dog task's ``render`` hook (pi2_sim/tasks.py), which ``pi2 report`` calls: one strip with a row
    per policy at the same times (``stem``.png; the first two policies), and with ``video`` one MP4 each
    (``stem``_<label>.mp4)."""
    labels = list(thetas)[:2]
    path = stem.with_name(stem.name + ".png")
    if len(labels) == 2:
        written = [render_dog_strip(thetas[labels[0]], thetas[labels[1]], path, labels=(labels[0], labels[1]),
                                    task=task)]
    else:
        written = [render_strip(task, thetas[labels[0]], path)]
    if video:
        for label, theta in thetas.items():
            name = "".join(c if c.isalnum() else "_" for c in label)
            written.append(render_video(task, theta, stem.with_name(f"{stem.name}_{name}.mp4")))
    return written
