"""vhc mode: an oscillation of the pole about upright on the virtual holonomic constraint
x = Φ(θ) = Σ vhc_coefficients[k] (θ - π)^k, orbitally stabilized by the transverse LQR (nmpc_ros/vhc)."""
import numpy as np

from ..config import ParameterError
from ..vhc.reduced import Constraint, oscillation
from ..vhc.transverse import TransverseLQR

CENTER = np.pi  # upright
ORBIT_WINDOW_S = 3.0     # [s] the end of a run judged as on the orbit or not (on_orbit)
AMPLITUDE_TOLERANCE = 0.06   # on the orbit: the amplitude within this fraction of the configured one
CONSTRAINT_TOLERANCE = 0.03  # [m] and the cart within this of the constraint x = Φ(θ)


class VHCMode:
    """The controller of ``model`` (the cart-pole: states [x, θ, ẋ, θ̇], one input) for the parameters
    vhc_coefficients, vhc_amplitude [rad], vhc_Q (3: I, y, ẏ), vhc_R. Raises ParameterError."""

    def __init__(self, model, p: dict):
        self.amplitude = p['vhc_amplitude']
        try:
            self.con = Constraint(model, p['vhc_coefficients'], CENTER)
            self.orbit = oscillation(self.con, p['vhc_amplitude'])
            self.lqr = TransverseLQR(self.con, self.orbit, p['vhc_amplitude'], p['vhc_Q'], p['vhc_R'])
        except ValueError as e:
            raise ParameterError(f'vhc: {e}') from e

    def command(self, x, u_lb, u_ub) -> np.ndarray:
        """u (1,) for the state x (4,); the pole angle taken within π of upright (a full turn is the
        same state)."""
        x = np.array(x, float)
        x[1] = CENTER + (x[1] - CENTER + np.pi) % (2 * np.pi) - np.pi
        return np.array([self.lqr.control(x, float(u_lb[0]), float(u_ub[0]))])

    def start(self) -> list:
        """[x, θ] where the simulator starts: at rest upright on the constraint, off the orbit (I = -θ̇*²
        at θ = π), an unstable equilibrium (`nmpc-ros launch` restarts the simulator there when the first
        command arrives); the transverse LQR pumps the pole out to the orbit."""
        return [float(self.con.phi(CENTER)[0]), CENTER]

    def on_orbit(self, t, x) -> dict:
        """Over the last ORBIT_WINDOW_S s of a run (times t (M,) [s], states x (M, 4)): the pole's amplitude
        about upright [rad], the largest |x - Φ(θ)| [m], and whether both are within tolerance of the orbit."""
        last = np.asarray(t) >= t[-1] - ORBIT_WINDOW_S
        theta = CENTER + (x[last, 1] - CENTER + np.pi) % (2 * np.pi) - np.pi
        amplitude = 0.5 * float(theta.max() - theta.min())
        off = float(np.max(np.abs(x[last, 0] - np.array([float(self.con.phi(th)[0]) for th in theta]))))
        return {'window_s': ORBIT_WINDOW_S, 'amplitude': amplitude, 'configured_amplitude': self.amplitude,
                'max_constraint_error': off,
                'on_orbit': bool(abs(amplitude - self.amplitude) < AMPLITUDE_TOLERANCE * self.amplitude
                                 and off < CONSTRAINT_TOLERANCE)}
