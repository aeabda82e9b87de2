"""Off-screen rendering of a recorded run (MuJoCo's renderer, MUJOCO_GL=egl set by conftest.py)."""
import numpy as np
from PIL import Image

from nmpc_ros import config
from sim_node.render import render_gif


def test_render_gif_shows_the_motion(tmp_path):
    t = np.linspace(0.0, 2.0, 201)
    qpos = np.stack([0.5 * np.sin(2 * t), np.pi * t / 2], axis=1)  # the cart moves, the pole swings up
    path = tmp_path / 'run.gif'
    frames = render_gif(config.config_dir() / 'models' / 'cartpole.xml', t, qpos, path, fps=10.0)
    gif = Image.open(path)
    assert frames == gif.n_frames == 20 and gif.size == (480, 360)
    first = np.asarray(gif.convert('RGB'), float)
    gif.seek(frames - 1)
    last = np.asarray(gif.convert('RGB'), float)
    assert first.std() > 5.0  # a picture, not a blank frame
    assert np.abs(first - last).mean() > 0.5  # the robot moved between the first and last frame
