"""Headless rendering of dog roll-outs (TinyRenderer in DIRECT mode): frames, strip PNG, MP4."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pybullet")

from pi2_sim import render


def test_frames_at_times_show_the_dog_moving(dog_task):
    frames, meas = render.render_dog_frames(
        dog_task.initial_theta(), times=(0.0, 0.55, 2.0), width=96, height=72, task=dog_task
    )
    assert len(frames) == 3
    for f in frames:
        assert f.shape == (72, 96, 3) and f.dtype == np.uint8
        assert f.std() > 5  # not a blank image
    assert np.abs(frames[0].astype(int) - frames[2].astype(int)).mean() > 1  # the dog moved
    assert meas["across"] == 0.0  # the demonstration straddles


def test_strip_png_and_mp4_are_written(tmp_path, dog_task):
    theta = dog_task.initial_theta()
    png = render.render_dog_strip(theta, theta, tmp_path / "strip.png", times=(0.0, 2.0))
    assert png.stat().st_size > 1000 and png.read_bytes()[:4] == b"\x89PNG"
    pytest.importorskip("imageio_ffmpeg")
    mp4 = render.render_dog_video(theta, tmp_path / "jump.mp4", fps=10, width=96, height=72)
    assert mp4.stat().st_size > 1000
    assert b"ftyp" in mp4.read_bytes()[:32]


def test_report_form_one_row_strip(tmp_path, dog_task):
    png = render.render_strip(dog_task, dog_task.initial_theta(), tmp_path / "one.png", times=(0.0, 2.0))
    assert png.stat().st_size > 1000
