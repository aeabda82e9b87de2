"""Single shooting: only the controls are decision variables; the states follow by integration from x0."""

from .shooting import Shooting


class SingleShooting(Shooting):
    name = 'single_shooting'

    def _transcribe(self, h):
        x = self.p_x0
        X, U = [x], []
        for k in range(self.N):
            u = self.control(k / self.N)
            self.stage(x, u, k / self.N)
            x, q = self.step(k, x, u, h)
            self.J += q
            X.append(x)
            U.append(u)
        U.append(U[-1])
        return X, U, {}
