"""Multiple shooting: states at every knot are decision variables, tied by continuity (gap) constraints
x_{k+1} - F(x_k, u_k) = 0, written in that orientation for fatrop's structure detection."""
from .shooting import Shooting


class MultipleShooting(Shooting):
    name = 'multiple_shooting'

    def _transcribe(self, h):
        x = self.state(0.0)
        self.initial_state(x)
        X, U = [x], []
        for k in range(self.N):
            u = self.control(k / self.N)
            self.stage(x, u, k / self.N)
            x_end, q = self.step(k, x, u, h)
            self.J += q
            x = self.state((k + 1) / self.N)
            self.equal(x - x_end, (k + 1) / self.N)
            X.append(x)
            U.append(u)
        U.append(U[-1])
        return X, U, {}
