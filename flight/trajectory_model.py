"""The optimal-control problem behind the trajectory generator, built once in CasADi.

Model: a kinematic coordinated-turn point mass in level flight carried by a steady wind
``(w_e, w_n)`` (m/s, the velocity of the air mass; zero in still air), state
``x = (east, north, heading psi, bank phi, airspeed V)`` (m, m, rad, rad, m/s; ``psi`` is the
heading through the air, ``V`` the true airspeed), control
``u = (bank rate p, longitudinal acceleration a)`` (rad/s, m/s^2)::

    east' = V sin(psi) + w_e    north' = V cos(psi) + w_n    psi' = g tan(phi) / V
    phi' = p    V' = a

A coordinated turn turns the velocity *through the air*, so the bank, bank-rate and speed limits
are the air-relative ones whatever the wind; the wind only carries the aircraft. Downwind the
ground track of a turn at a given bank is wider (a trochoid), so a generator that knew no wind
would plan turns the aircraft can only fly at a larger bank than it was given.

Transcription: direct multiple shooting over ``K`` waypoint segments of ``M`` intervals each,
piecewise-constant controls, ``substeps`` RK4 steps per interval (``dense_substeps`` finer
ones for the output samples). Segment ``j`` ends exactly at
waypoint ``j``'s scheduled time, so each box constraint sits on a node. Segment durations,
waypoint positions, tolerances and weights are parameters, so one solver serves every replan.

Solvers: ipopt (general sparse interior point) or fatrop (an interior point for optimal-control
structure, a Riccati recursion per iteration). For fatrop the same NLP is handed over in stage
order (``x_k, u_k`` and, at a waypoint node, its box slack as a stage control; gap rows written
``x_{k+1} - F(x_k, u_k)``); :meth:`Ocp.solve` maps vectors and multipliers between that order
and the layout below, so callers see one layout whichever solver runs. On the paper scenario's
replans fatrop takes 2.3 ms median against ipopt's 5.6 ms (``benchmarks/closed_loop.py``).

Because ``phi`` and ``V`` are linear in time inside an interval, node bounds on them (and the
control bounds) hold along the whole continuous trajectory, not only at nodes. The load-factor
limit of a level turn, ``1 / cos(phi) <= n_max``, is a bank bound and is folded into it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from flight.envelope import G0
from flight.solver_cache import compiled_nlpsol

NX = 5
"""State size: east, north, heading, bank, airspeed."""
NU = 2
"""Control size: bank rate, longitudinal acceleration."""


@dataclass(frozen=True)
class OcpWeights:
    """Cost weights (dimensionless; each term is scaled by its limit or tolerance)."""

    bank_rate: float = 1.0
    accel: float = 1.0
    bank: float = 0.05
    speed: float = 0.02
    centre: float = 0.5
    slack_linear: float = 200.0
    slack_quadratic: float = 20.0


@dataclass
class Ocp:
    """A built solver and the layout of its decision vector ``w`` and parameter vector ``p``.

    ``w = [X (NX, N+1) column-major, U (NU, N) column-major, S (K,)]``; constraints
    ``g = [gap rows F(x_k, u_k) - x_{k+1} (NX N), box rows (4 K)]``;
    ``p = [segment durations (K,), waypoint east/north (2K,), tolerances (K,), weights (K,),
    cruise speed, wind east, wind north]``. ``dense(X, U, H, W)`` returns the
    (NX, N*dense_substeps + 1) states of a finer RK4 from each node with that interval's control
    in wind ``W`` (2,) (the reference's samples).

    :meth:`solve` and :meth:`dense_states` call the functions through CasADi buffers on numpy
    memory (:func:`call_buffered`), the same evaluation without the conversions to and from
    ``DM`` that a Python call makes (a quarter of a warm replan's time).
    """

    solver: ca.Function
    warm_solver: ca.Function
    dense: ca.Function
    n_seg: int
    per_seg: int
    substeps: int
    dense_substeps: int
    lbg: NDArray[np.float64]
    ubg: NDArray[np.float64]
    perm_w: NDArray[np.int64] | None = None
    perm_g: NDArray[np.int64] | None = None
    sign_g: NDArray[np.float64] | None = None
    _buffers: dict[str, FunctionBuffer] = field(default_factory=dict, init=False, repr=False)

    def solve(
        self, *, warm: bool, x0: NDArray[np.float64], p: NDArray[np.float64],
        lbx: NDArray[np.float64], ubx: NDArray[np.float64],
        lam_x0: NDArray[np.float64] | None = None, lam_g0: NDArray[np.float64] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], dict[str, Any]]:
        """Solve once; returns ``w``, ``lam_x``, ``lam_g`` in this layout and the solver stats.

        ``warm`` picks the warm-start solver; ``lam_x0``/``lam_g0`` are used when both given
        (else the multipliers start at 0, the solver's default).
        """
        buf = self._buffer("warm" if warm else "cold")
        pw, pg, sg = self.perm_w, self.perm_g, self.sign_g
        if pw is None or pg is None or sg is None:
            if lam_x0 is None or lam_g0 is None:
                lam_x0, lam_g0 = np.zeros(x0.size), np.zeros(self.lbg.size)
            w, lam_x, lam_g = buf.call([x0, p, lbx, ubx, self.lbg, self.ubg, lam_x0, lam_g0])
            return w, lam_x, lam_g, buf.stats()
        if lam_x0 is None or lam_g0 is None:
            lx0, lg0 = np.zeros(pw.size), np.zeros(pg.size)
        else:
            lx0, lg0 = lam_x0[pw], lam_g0[pg] * sg
        x, lx, lg = buf.call([x0[pw], p, lbx[pw], ubx[pw], self.lbg[pg], self.ubg[pg], lx0, lg0])
        w = np.empty(pw.size)
        lam_x = np.empty(pw.size)
        lam_g = np.empty(pg.size)
        w[pw] = x
        lam_x[pw] = lx
        lam_g[pg] = lg * sg
        return w, lam_x, lam_g, buf.stats()

    def dense_states(
        self, w: NDArray[np.float64], h: NDArray[np.float64], wind: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """``dense`` of the states and controls in ``w``, interval lengths ``h`` (N,) s, ``wind``.

        Returns (NX, N*dense_substeps + 1). (``w`` keeps X and U column-major, as ``dense``
        takes them.)
        """
        nx_all, nu_all = NX * (self.n_int + 1), NU * self.n_int
        (out,) = self._buffer("dense").call([w[:nx_all], w[nx_all : nx_all + nu_all], h, wind])
        return out.reshape(-1, NX).T

    def __getstate__(self) -> dict[str, Any]:
        """Pickle without the buffers (bound to this process's memory; made again on use)."""
        return {k: v for k, v in self.__dict__.items() if k != "_buffers"} | {"_buffers": {}}

    def _buffer(self, role: str) -> FunctionBuffer:
        """Return the buffer of the cold or warm solver or of ``dense`` (made on first use)."""
        buf = self._buffers.get(role)
        if buf is None:
            if role == "dense":
                buf = FunctionBuffer(self.dense, (0,))
            else:  # x, lam_x, lam_g
                buf = FunctionBuffer(self.warm_solver if role == "warm" else self.solver, (0, 3, 4))
            self._buffers[role] = buf
        return buf

    @property
    def n_int(self) -> int:
        """Number of shooting intervals ``N = K * M``."""
        return self.n_seg * self.per_seg

    def split(
        self, w: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Unpack ``w`` into X (NX, N+1), U (NU, N) and slacks S (K,)."""
        nx_all = NX * (self.n_int + 1)
        nu_all = NU * self.n_int
        x = w[:nx_all].reshape(self.n_int + 1, NX).T
        u = w[nx_all : nx_all + nu_all].reshape(self.n_int, NU).T
        return x, u, w[nx_all + nu_all :]

    def pack(
        self, x: NDArray[np.float64], u: NDArray[np.float64], s: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Inverse of :meth:`split`."""
        return np.concatenate([x.T.ravel(), u.T.ravel(), s])

    def waypoint_nodes(self) -> NDArray[np.int64]:
        """Node index at which each waypoint's box is imposed: (K,)."""
        return (np.arange(1, self.n_seg + 1) * self.per_seg).astype(np.int64)


class FunctionBuffer:
    """A CasADi function evaluated on numpy memory (``Function.buffer``), not through ``DM``.

    The same evaluation as calling the function (its own memory, the same inputs), without
    converting each input to a ``DM`` and each output back to an array. ``outputs``: the
    indices of the outputs every call returns (the others are never bound, so not written).
    """

    def __init__(self, f: ca.Function, outputs: tuple[int, ...]) -> None:
        self.f = f
        self.outputs = outputs
        self._buf, self._eval = f.buffer()
        self._n_in = [int(f.nnz_in(i)) for i in range(f.n_in())]
        self._n_out = [int(f.nnz_out(i)) for i in outputs]

    def call(self, args: list[NDArray[np.float64]]) -> list[NDArray[np.float64]]:
        """Evaluate on ``args`` (every input, dense, column-major).

        Returns the :attr:`outputs`, in that order, each as a new flat array.
        """
        if len(args) != len(self._n_in):
            raise ValueError(f"{self.f.name()} takes {len(self._n_in)} inputs, got {len(args)}")
        ins = [np.ascontiguousarray(a, dtype=np.float64) for a in args]  # alive until _eval
        for i, a in enumerate(ins):
            if a.size != self._n_in[i]:
                raise ValueError(f"{self.f.name()} input {i} ({self.f.name_in(i)}) takes "
                                 f"{self._n_in[i]} values, got {a.size}")  # fmt: skip
            # (CasADi's stub asks for a size too; the binding takes it from the buffer)
            self._buf.set_arg(i, memoryview(a))  # type: ignore[call-arg, arg-type]
        res = [np.empty(n) for n in self._n_out]
        for i, out in zip(self.outputs, res, strict=True):
            self._buf.set_res(i, memoryview(out))  # type: ignore[call-arg, arg-type]
        try:
            self._eval()
        except SystemError as err:
            # a signal handler raised (Ctrl-C, or SIGTERM handled as it) while the solver ran:
            # the binding returns with that exception pending and Python wraps it; raise it
            cause = err.__cause__ or err.__context__
            if cause is None:
                raise
            raise cause from None
        return res

    def stats(self) -> dict[str, Any]:
        """Return the statistics of the last evaluation (``Function.stats``)."""
        return dict(self._buf.stats())


def _rk4_substeps(x: ca.SX, u: ca.SX, h: ca.SX, wind: ca.SX, substeps: int) -> list[ca.SX]:
    """States after each of ``substeps`` RK4 steps of length ``h / substeps`` in ``wind`` (2,)."""

    def f(s: ca.SX) -> ca.SX:
        return ca.vertcat(
            s[4] * ca.sin(s[2]) + wind[0],
            s[4] * ca.cos(s[2]) + wind[1],
            G0 * ca.tan(s[3]) / s[4],
            u[0],
            u[1],
        )

    dt = h / substeps
    out = []
    for _ in range(substeps):
        k1 = f(x)
        k2 = f(x + dt / 2 * k1)
        k3 = f(x + dt / 2 * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(x)
    return out


def build_ocp(
    *,
    n_seg: int,
    per_seg: int,
    substeps: int,
    dense_substeps: int,
    bank_max: float,
    bank_rate_max: float,
    accel_max: float,
    weights: OcpWeights,
    solver_options: dict[str, Any],
    warm_options: dict[str, Any],
    solver: str = "ipopt",
    compiled_in: Path | None = None,
) -> Ocp:
    """Build the parametric multiple-shooting NLP and its solver once.

    Two solvers share the NLP: ``solver_options`` for cold starts, ``warm_options`` for starts
    from a shifted previous solution (primal and dual). Bounds (envelope, initial state) are not
    baked in: they go in as ``lbx``/``ubx`` per solve.
    ``bank_max`` (rad), ``bank_rate_max`` (rad/s) and ``accel_max`` (m/s^2) only scale the cost.
    ``solver``: ``"ipopt"`` or ``"fatrop"`` (the options dicts are that plugin's).
    ``compiled_in``: a folder of compiled solvers (:mod:`flight.solver_cache`) to load them
    from, or compile them into; None solves on CasADi's virtual machine.
    """
    if solver not in ("ipopt", "fatrop"):
        raise ValueError(f"solver must be 'ipopt' or 'fatrop', got {solver!r}")
    n_int = n_seg * per_seg
    xs = ca.SX.sym("x", NX, n_int + 1)
    us = ca.SX.sym("u", NU, n_int)
    sl = ca.SX.sym("s", n_seg)
    dur = ca.SX.sym("dur", n_seg)
    wp = ca.SX.sym("wp", 2, n_seg)
    tol = ca.SX.sym("tol", n_seg)
    wgt = ca.SX.sym("wgt", n_seg)
    v_ref = ca.SX.sym("v_ref")
    wind = ca.SX.sym("wind", 2)

    step_fn, sub_fn = _step_functions(substeps, dense_substeps)

    cost, g, lbg, ubg = _transcribe(
        xs, us, sl, (dur, wp, tol, wgt, v_ref, wind), step_fn, per_seg,
        (bank_max, bank_rate_max, accel_max), weights,
    )
    p = ca.vertcat(dur, ca.vec(wp), tol, wgt, v_ref, wind)
    perm_w = perm_g = sign_g = None
    if solver == "ipopt":
        nlp = {"x": ca.vertcat(ca.vec(xs), ca.vec(us), sl), "p": p, "f": cost,
               "g": ca.vertcat(*g)}  # fmt: skip
    else:
        nlp, perm_w, perm_g, sign_g, dims = _stage_order(xs, us, sl, g, p, cost, per_seg)
        solver_options = solver_options | dims
        warm_options = warm_options | dims
    if compiled_in is None:
        nlp_solver = ca.nlpsol("trajectory", solver, nlp, solver_options)
        warm_solver = ca.nlpsol("trajectory_warm", solver, nlp, warm_options)
    else:
        nlp_solver = compiled_nlpsol("trajectory", solver, nlp, solver_options, compiled_in)
        warm_solver = compiled_nlpsol("trajectory_warm", solver, nlp, warm_options, compiled_in)
    return Ocp(
        solver=nlp_solver,
        warm_solver=warm_solver,
        dense=_dense_function(sub_fn, n_int),
        n_seg=n_seg,
        per_seg=per_seg,
        substeps=substeps,
        dense_substeps=dense_substeps,
        lbg=np.asarray(lbg),
        ubg=np.asarray(ubg),
        perm_w=perm_w,
        perm_g=perm_g,
        sign_g=sign_g,
    )


def _step_functions(substeps: int, dense_substeps: int) -> tuple[ca.Function, ca.Function]:
    """One interval's RK4 step (``substeps`` steps) and its states at ``dense_substeps``."""
    xk = ca.SX.sym("xk", NX)
    uk = ca.SX.sym("uk", NU)
    hk = ca.SX.sym("hk")
    wk = ca.SX.sym("wk", 2)
    step_fn = ca.Function(
        "step", [xk, uk, hk, wk], [_rk4_substeps(xk, uk, hk, wk, substeps)[-1]]
    )
    fine = _rk4_substeps(xk, uk, hk, wk, dense_substeps)
    return step_fn, ca.Function("sub", [xk, uk, hk, wk], [ca.horzcat(*fine)])


def _transcribe(
    xs: ca.SX, us: ca.SX, sl: ca.SX, params: tuple[ca.SX, ...], step_fn: ca.Function,
    per_seg: int, scales: tuple[float, float, float], weights: OcpWeights,
) -> tuple[ca.SX, list[ca.SX], list[float], list[float]]:
    """Cost, constraints and their bounds of the multiple-shooting problem.

    Per interval the RK4 continuity rows and the running cost (``scales``: bank, bank rate and
    acceleration limits); per waypoint the four one-sided box rows and the box cost.
    """
    dur, wp, tol, wgt, v_ref, wind = params
    bank_max, bank_rate_max, accel_max = scales
    n_seg, n_int = wp.shape[1], us.shape[1]
    cost = ca.SX(0)
    g = []
    lbg: list[float] = []
    ubg: list[float] = []
    for k in range(n_int):
        seg = k // per_seg
        h = dur[seg] / per_seg
        g.append(step_fn(xs[:, k], us[:, k], h, wind) - xs[:, k + 1])
        lbg += [0.0] * NX
        ubg += [0.0] * NX
        cost += h * (
            weights.bank_rate * (us[0, k] / bank_rate_max) ** 2
            + weights.accel * (us[1, k] / accel_max) ** 2
            + weights.bank * (xs[3, k + 1] / bank_max) ** 2
            + weights.speed * ((xs[4, k + 1] - v_ref) / v_ref) ** 2
        )
    for j in range(n_seg):
        node = (j + 1) * per_seg
        d = xs[0:2, node] - wp[:, j]
        # |d_e|, |d_n| <= tol + s, written as four one-sided linear rows.
        g.append(ca.vertcat(d - tol[j] - sl[j], -d - tol[j] - sl[j]))
        lbg += [-np.inf] * 4
        ubg += [0.0] * 4
        cost += wgt[j] * (
            weights.centre * ca.sumsqr(d) / tol[j] ** 2
            + weights.slack_linear * sl[j]
            + weights.slack_quadratic * sl[j] ** 2
        )
    return cost, g, lbg, ubg


def _dense_function(sub_fn: ca.Function, n_int: int) -> ca.Function:
    """CasADi function of the states at every RK4 substep, from nodes, controls, steps, wind."""
    xd = ca.SX.sym("X", NX, n_int + 1)
    ud = ca.SX.sym("U", NU, n_int)
    hd = ca.SX.sym("H", n_int)
    wd = ca.SX.sym("W", 2)
    cols = [xd[:, 0]]
    for k in range(n_int):
        cols.append(sub_fn(xd[:, k], ud[:, k], hd[k], wd))
    return ca.Function("dense", [xd, ud, hd, wd], [ca.horzcat(*cols)])


def _stage_order(
    xs: ca.SX, us: ca.SX, sl: ca.SX, g: list[ca.SX], p: ca.SX, cost: ca.SX, per_seg: int
) -> tuple[dict[str, ca.SX], NDArray[np.int64], NDArray[np.int64], NDArray[np.float64],
           dict[str, Any]]:  # fmt: skip
    """Reorder the NLP into fatrop's stage order; return it, the index maps and stage sizes.

    Returns ``(nlp, perm_w, perm_g, sign_g, dims)``: stage vector ``= w[perm_w]``, stage
    constraints ``= sign_g * g[perm_g]`` (gap rows negated into ``x_{k+1} - F``), and the
    ``nx``/``nu``/``ng``/``N`` options of fatrop's manual structure.
    """
    n_int = us.shape[1]
    n_x_all, n_u_all = NX * (n_int + 1), NU * n_int
    wv: list[ca.SX] = []
    gv: list[ca.SX] = []
    pw: list[int] = []
    pg: list[int] = []
    sg: list[float] = []
    nx: list[int] = []
    nu: list[int] = []
    ng: list[int] = []
    for k in range(n_int + 1):
        wv.append(xs[:, k])
        pw += range(NX * k, NX * (k + 1))
        n_u = n_g = 0
        if k < n_int:
            wv.append(us[:, k])
            pw += range(n_x_all + NU * k, n_x_all + NU * (k + 1))
            n_u += NU
        if k > 0 and k % per_seg == 0:
            j = k // per_seg - 1
            wv.append(sl[j])
            pw.append(n_x_all + n_u_all + j)
            n_u += 1
        if k < n_int:
            gv.append(-g[k])
            pg += range(NX * k, NX * (k + 1))
            sg += [-1.0] * NX
        if k > 0 and k % per_seg == 0:
            j = k // per_seg - 1
            gv.append(g[n_int + j])
            pg += range(NX * n_int + 4 * j, NX * n_int + 4 * (j + 1))
            sg += [1.0] * 4
            n_g = 4
        nx.append(NX)
        nu.append(n_u)
        ng.append(n_g)
    nlp = {"x": ca.vertcat(*wv), "p": p, "f": cost, "g": ca.vertcat(*gv)}
    dims = {"structure_detection": "manual", "nx": nx, "nu": nu, "ng": ng, "N": n_int}
    return (nlp, np.asarray(pw, dtype=np.int64), np.asarray(pg, dtype=np.int64),
            np.asarray(sg), dims)  # fmt: skip
