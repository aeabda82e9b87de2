"""Robot models: x' = f(x, u) in CasADi, parameters read from each robot's MJCF file."""
from . import acrobot, cartpole, lander, mjcf, pendulum, quadrotor, unicycle
from .base import Model

FROM_MJCF = {
    'acrobot': acrobot.from_mjcf,
    'cartpole': cartpole.from_mjcf,
    'pendulum': pendulum.from_mjcf,
    'quadrotor': quadrotor.from_mjcf,
    'lander': lander.from_mjcf,
    'diffdrive': unicycle.from_mjcf,
}


def load(kind: str, mjcf_path) -> Model:
    """The CasADi model of robot ``kind`` with the physics stated in the MJCF file ``mjcf_path``."""
    if kind not in FROM_MJCF:
        raise ValueError(f'unknown model {kind!r}; known: {", ".join(sorted(FROM_MJCF))}')
    return FROM_MJCF[kind](mjcf.load(mjcf_path))


__all__ = ['Model', 'load', 'FROM_MJCF']
