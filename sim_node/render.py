"""Off-screen rendering of a recorded run with MuJoCo (MUJOCO_GL=egl or osmesa; no display needed)."""
import numpy as np
from PIL import Image


def check():
    """Raise ValueError, with the fix, if MuJoCo cannot render off-screen in this process."""
    import mujoco
    try:
        with mujoco.Renderer(mujoco.MjModel.from_xml_string('<mujoco/>'), height=8, width=8):
            pass
    except Exception as e:  # mujoco.FatalError, or an OpenGL library that fails to load
        raise ValueError(f'off-screen rendering does not work here ({e}); it needs MUJOCO_GL=egl (or osmesa) '
                         'and the EGL libraries: apt-get install -y libegl1 libgl1-mesa-dri') from None


def render_gif(mjcf_path, t, qpos, path, fps: float = 20.0, camera: str = 'side', size=(480, 360)):
    """Write an animated GIF of joint positions qpos (M, nq) at times t (M,) [s], resampled to ``fps``."""
    import mujoco
    model = mujoco.MjModel.from_xml_path(str(mjcf_path))
    data = mujoco.MjData(model)
    frames = []
    with mujoco.Renderer(model, height=size[1], width=size[0]) as renderer:
        for ti in np.arange(t[0], t[-1], 1.0 / fps):
            data.qpos[model.jnt_qposadr] = [np.interp(ti, t, qpos[:, j]) for j in range(qpos.shape[1])]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=camera)
            frames.append(Image.fromarray(renderer.render()))
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=int(1000 / fps), loop=0)
    return len(frames)
