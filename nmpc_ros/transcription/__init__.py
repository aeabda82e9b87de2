"""Direct transcriptions of an OCP into an NLP, interchangeable behind one interface (``Transcription``)."""
from .base import Transcription
from .hermite_simpson import HermiteSimpson
from .multiple_shooting import MultipleShooting
from .radau import Radau
from .single_shooting import SingleShooting
from .trapezoidal import Trapezoidal

METHODS = {c.name: c for c in (SingleShooting, MultipleShooting, Trapezoidal, HermiteSimpson, Radau)}


def create(method: str, ocp, N: int, integrator: str = 'rk4', steps: int = 1, degree: int = 3,
           stagewise: bool = False) -> Transcription:
    """Transcribe ``ocp`` on N intervals with ``method``; shooting methods use integrator/steps, radau degree,
    hermite_simpson ``stagewise`` (its form for fatrop)."""
    if method not in METHODS:
        raise ValueError(f'unknown method {method!r}; known: {", ".join(METHODS)}')
    cls = METHODS[method]
    if issubclass(cls, (SingleShooting, MultipleShooting)):
        return cls(ocp, N, integrator=integrator, steps=steps)
    if cls is Radau:
        return cls(ocp, N, degree=degree)
    if cls is HermiteSimpson:
        return cls(ocp, N, stagewise=stagewise)
    return cls(ocp, N)


__all__ = ['Transcription', 'METHODS', 'create', 'SingleShooting', 'MultipleShooting', 'Trapezoidal',
           'HermiteSimpson', 'Radau']
