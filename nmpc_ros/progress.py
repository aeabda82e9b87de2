"""Progress of an NLP solve, one report per iteration, through CasADi's ``iteration_callback`` option.

The callback sees each iterate (x, f, g, multipliers); it reports the iteration number, the objective
f and the constraint violation max(lbg - g, g - ubg, 0) to a listener, which can stop the solve by
returning True (ipopt then ends with User_Requested_Stop; sqpmethod likewise stops).
"""
import time

import casadi as ca
import numpy as np

SOLVERS = ('ipopt', 'sqpmethod')   # the backends that call an iteration_callback


class Progress(ca.Callback):
    """An iteration_callback for an NLP with nw variables and ng constraints.

    Before each solve, ``start(lbg, ubg, listener)`` sets the constraint bounds (ng,) and the listener
    ``listener(iteration, objective, violation, elapsed [s]) -> bool stop`` (None: report nothing).
    """

    def __init__(self, name: str, nw: int, ng: int):
        ca.Callback.__init__(self)
        self.nw, self.ng = nw, ng
        self.lbg = self.ubg = np.zeros(ng)
        self.listener, self.iteration, self.started, self.stopped = None, 0, 0.0, False
        self.construct(name, {})

    def start(self, lbg, ubg, listener):
        self.lbg, self.ubg = np.asarray(lbg, float), np.asarray(ubg, float)
        self.listener, self.iteration, self.started = listener, 0, time.perf_counter()

    def stop(self):
        """From any thread, for good: the running solve and every later one stop at their next iteration."""
        self.stopped = True

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return 'stop'

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        size = {'f': 1, 'x': self.nw, 'lam_x': self.nw, 'g': self.ng, 'lam_g': self.ng}.get(name)
        return ca.Sparsity.dense(size) if size is not None else ca.Sparsity(0, 0)

    def eval(self, arg):
        self.iteration += 1
        if self.stopped or self.listener is None:  # (nobody asks: no conversions)
            return [int(self.stopped)]
        values = dict(zip((ca.nlpsol_out(i) for i in range(ca.nlpsol_n_out())), arg))
        g = np.array(values['g']).ravel()
        violation = float(np.max(np.maximum(0.0, np.maximum(self.lbg - g, g - self.ubg)), initial=0.0))
        stop = self.listener(self.iteration - 1, float(values['f']), violation, time.perf_counter() - self.started)
        return [1 if stop else 0]
