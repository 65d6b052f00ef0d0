"""
The coupled rigid–elastic stepper (doc/design.md §4): a pure function of basis, config, inputs.

Coordinates: rigid pose (p in ``world`` ENU, unit quaternion q = [x, y, z, w], body→world)
and body velocity ν = [v, ω] of ``base_link`` (FLU, origin at the structural cg); wet
elastic modal coordinates η, η̇.

* Rigid body — Fossen's form with the rigid added mass inside the mass matrix:
  (M_RB + A_rr) ν̇ + C_RB(ν)ν + C_A(ν)ν + D(ν)ν + g(q) = τ, integrated by a 4th-order
  Lie-group Runge–Kutta scheme (RKMK4, exact exponential-map attitude updates, so it cannot
  fail at any rotation rate) with τ held over the step (:func:`.rigid.rkmk4_step`). τ is
  the commanded wrench moved from the thrust point (x_t, 0, 0) to the origin:
  M_o = M + r_t × F.
* Elastic modes — because the wet modes are (M + A)-orthogonal to the rigid shapes, the body
  frame is a mean axis and the modal equations decouple from the rigid accelerations:
  η̈_k + 2ζ_kω_k η̇_k + ω_k² η_k = ψ_kᵀ f, advanced by their exact zero-order-hold transition
  (:mod:`.zoh`). The nodal load f in the body frame is the commanded wrench as consistent
  nodal loads at the thrust point, gravity of the structural mass (M·T·g_b) and buoyancy of
  the wetted volume (−M_ρ·T·g_b, M_ρ the consistent mass matrix of the displaced line
  density), with g_b = Rᵀ(0, 0, −g) held at the mean of its start- and end-of-step values.

* Vehicle loads (``basis.hydrodynamics``, :mod:`..loads.vehicle_loads`): cross-flow and axial drag,
  hull lift and fins on strips along the beam, from each section's velocity relative to the
  water (rigid + elastic − current ``config.current_velocity``), added to τ at every RKMK4
  stage and, as ψᵀPf from the step-start state, to the modal loads (:meth:`Stepper._step_loads`).
  With ``hydrodynamics`` None the stepper is the one without them, bit for bit.

State and outputs are the records of :mod:`.state`; ``State`` and ``Outputs`` are also
importable from here. Inputs are held over each step, so the state after k steps is a
deterministic function of the basis, the configuration and the sequence of held commands;
numpy reductions are evaluated in a fixed order, so the same inputs give bit-identical
outputs.
"""
from __future__ import annotations

import numpy as np

from . import fast
from .blas import built_with_one_blas_thread
from .config import check_station, resolve_body_limits, RunConfig
from .rigid import _rkmk4, RigidBodyModel, rkmk4_step
from .state import Outputs, State
from .zoh import ModalZOH
from ..loads.vehicle_loads import TERMS, VehicleLoads
from ..modal.beam import assemble, distributed_mass_matrix, interpolate, point_load_matrix
from ..modal.dofs import rigid_shapes

__all__ = ['Stepper', 'State', 'Outputs', 'quaternion_from_rpy', 'rotation_matrix',
           'select_modes', 'inertia_relief_flexibility', 'residual_flexibility']


def quaternion_from_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """[x, y, z, w] of the intrinsic Z-Y-X (yaw, pitch, roll) rotation."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.array([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy])


def rotation_matrix(q: np.ndarray) -> np.ndarray:
    """Body→world rotation matrix of q = [x, y, z, w]."""
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def select_modes(freq_hz: np.ndarray, *, max_modes: int = 0,
                 max_frequency_hz: float = 0.0) -> np.ndarray:
    """
    Return the indices of the retained wet modes, in ascending basis order.

    The lowest frequencies are retained first, truncated by count and/or frequency.
    """
    order = np.argsort(freq_hz, kind='stable')
    if max_frequency_hz > 0:
        order = order[freq_hz[order] <= max_frequency_hz]
    if max_modes > 0:
        order = order[:max_modes]
    return np.sort(order)


def inertia_relief_flexibility(K: np.ndarray, B: np.ndarray, T: np.ndarray,
                               loads: np.ndarray) -> np.ndarray:
    """
    Return the static deflection of a free body under ``loads`` (columns) with inertia relief.

    K u = f − B T a with a = (TᵀBT)⁻¹ Tᵀ f (the rigid acceleration the loads give the body
    of mass B), and the mean-axis condition Tᵀ B u = 0; solved as one augmented system.
    """
    BT = B @ T
    a = np.linalg.solve(T.T @ BT, T.T @ loads)
    rhs = loads - BT @ a
    n, r = K.shape[0], T.shape[1]
    aug = np.block([[K, BT], [BT.T, np.zeros((r, r))]])
    sol = np.linalg.solve(aug, np.vstack([rhs, np.zeros((r, loads.shape[1]))]))
    return sol[:n]


def residual_flexibility(basis, psi: np.ndarray, omega: np.ndarray,
                         loads: np.ndarray) -> np.ndarray:
    """Deflection of ``loads`` not carried by the retained modes: G_IR f − Ψ Ω⁻² Ψᵀ f."""
    K, _ = assemble(np.asarray(basis.nodes_x, dtype=float), basis.props, basis.beam_model)
    B = basis.mass_matrix + basis.added_mass_matrix
    T = rigid_shapes(np.asarray(basis.nodes_x, dtype=float), 0.0)
    full = inertia_relief_flexibility(K, B, T, loads)
    return full - psi @ ((psi.T @ loads) / (omega ** 2)[:, None])


class Stepper:
    """
    Precomputed coupled stepper for one basis and configuration.

    Parameters
    ----------
    basis : hydroelastic_ros.io.files.basis.Basis (duck-typed: core does not import io)
    config : RunConfig

    Attributes
    ----------
    compiled : fast.BlockStepper or None
        The compiled path: the C stepper of these coefficients, or None when the Python
        loop runs (the library missing or refused, or ``HYDROELASTIC_PURE_PYTHON=1``).

    """

    @built_with_one_blas_thread
    def __init__(self, basis, config: RunConfig):
        self.compiled = None            # (until the coefficients are known: at the end)
        self.basis = basis
        self.config = config
        self.dt = self.config.dt
        x = np.asarray(basis.nodes_x, dtype=float)
        self.thrust_x = check_station('thrust_point_x', basis.x_tail_m if config.thrust_point_x
                                      is None else config.thrust_point_x, x)
        self.tip_x = check_station('tip_station_x', basis.x_nose_m if config.tip_station_x
                                   is None else config.tip_station_x, x)
        keep = select_modes(basis.wet_freq_hz, max_modes=config.max_modes,
                            max_frequency_hz=config.max_mode_frequency_hz)
        self.mode_index = keep
        self.mode_names = tuple(str(n) for n in np.asarray(basis.wet_names)[keep])
        psi = np.asarray(basis.wet_shapes, dtype=float)[:, keep]
        self.psi = psi
        self.omega = 2 * np.pi * np.asarray(basis.wet_freq_hz, dtype=float)[keep]
        if config.modal_damping_ratios:
            if len(config.modal_damping_ratios) != keep.size:
                raise ValueError(f'modal_damping_ratios: expected {keep.size} values (retained '
                                 f'modes), got {len(config.modal_damping_ratios)}')
            zeta = np.array(config.modal_damping_ratios, dtype=float)
        else:
            zeta = np.full(keep.size, config.modal_damping_ratio)
        self.zeta = zeta
        self.zoh = ModalZOH(self.omega, zeta, self.dt)
        # loads projected on the retained modes
        P = point_load_matrix(x, self.thrust_x, basis.beam_model, basis.props)   # (6n, 6)
        self.psi_thrust = psi.T @ P                                               # (k, 6)
        T = rigid_shapes(x, 0.0)[:, :3]                                           # translations
        g = config.gravity_mps2
        Mrho = distributed_mass_matrix(x, basis.displaced_line_density, basis.beam_model,
                                       basis.props)
        # generalized force per unit body-frame acceleration vector of gravity
        self.psi_weight = psi.T @ (basis.mass_matrix @ T) if g > 0 else np.zeros((keep.size, 3))
        self.psi_buoy = -(psi.T @ (Mrho @ T)) if g > 0 else np.zeros((keep.size, 3))
        self.psi_gravity = self.psi_weight + self.psi_buoy                        # (k, 3)
        # static correction of the truncated modes (mode-acceleration method): the deflection
        # of the thrust-point wrench (6 columns) and of the weight/buoyancy (3) not carried
        # by the retained modes
        load_cols = np.hstack([P, basis.mass_matrix @ T - Mrho @ T])               # (6n, 9)
        self._resid = residual_flexibility(basis, psi, self.omega, load_cols)      # (6n, 9)
        self.set_tip_station(self.tip_x)
        self.station_x = x
        # the centre of gravity off the origin (on the hull axis): the basis holds the
        # inertia about the cg, I_g; the rigid model forms M_RB about the origin from it
        # (Fossen 2021 eq. 3.44)
        r_g = np.asarray(basis.centre_of_gravity_m, dtype=float)
        inertia = np.asarray(basis.inertia_kgm2, dtype=float)
        self.r_g = r_g
        self.rigid = RigidBodyModel(
            mass=basis.mass_kg, inertia=inertia,
            added_mass=np.asarray(basis.rigid_added_mass, dtype=float),
            linear_damping=np.diag(np.asarray(config.linear_damping, dtype=float)),
            quadratic_damping=np.asarray(config.quadratic_damping, dtype=float),
            gravity=g, displaced_mass=basis.displaced_mass_kg if g > 0 else 0.0,
            r_b=np.asarray(basis.centre_of_buoyancy_m, dtype=float),
            r_g=r_g if np.any(r_g) else None)
        self._rt = np.array([self.thrust_x, 0.0, 0.0])
        hydro = basis.hydrodynamics
        self.loads = (None if hydro is None else
                      VehicleLoads(hydro, x, basis.beam_model, basis.props, psi))
        #: The compiled path (:class:`.fast.BlockStepper`): the C stepper of this stepper's
        #: coefficients, which :meth:`advance`, :meth:`output_loads` and :meth:`outputs` use,
        #: as do the runner's deferred windows and the node's native loop. None when the
        #: Python loop runs: the library is missing or refused, or ``HYDROELASTIC_PURE_PYTHON``
        #: is set (:func:`.fast.block_stepper`).
        self.compiled: fast.BlockStepper | None = fast.block_stepper(self)

    @property
    def config(self) -> RunConfig:
        """
        Return the run configuration, with the body-derived defaults resolved.

        Assigning a configuration (the node does, on a parameter change) resolves a
        ``max_force_n`` / ``max_torque_nm`` of 0 from the basis again
        (:func:`.config.resolve_body_limits`: structural mass and body length), so
        ``stepper.config`` always holds the clamps that apply.
        """
        return self._config

    @config.setter
    def config(self, cfg: RunConfig) -> None:
        x = np.asarray(self.basis.nodes_x, dtype=float)
        self._config = resolve_body_limits(cfg, float(self.basis.mass_kg), float(x[-1] - x[0]))

    @built_with_one_blas_thread
    def set_tip_station(self, x_tip: float) -> None:
        """Move the tip-deflection station (body x, m); the state is unaffected."""
        x = np.asarray(self.basis.nodes_x, dtype=float)
        self.tip_x = check_station('tip_station_x', x_tip, x)
        f = interpolate(x, np.array([self.tip_x]), self.basis.beam_model, self.basis.props)
        tip_interp = np.vstack([f['u'][0], f['v'][0], f['w'][0]])                 # (3, 6n)
        self.tip_rows = tip_interp @ self.psi                                      # (3, k)
        tip_resid = tip_interp @ self._resid                                       # (3, 9)
        self.tip_resid_thrust = tip_resid[:, :6]
        self.tip_resid_gravity = (tip_resid[:, 6:] if self.config.gravity_mps2 > 0
                                  else np.zeros((3, 3)))
        # the same, one contiguous vector for the compiled outputs (fast.py)
        self.output_matrix = np.concatenate([self.tip_rows.reshape(-1),
                                             self.tip_resid_thrust.reshape(-1),
                                             self.tip_resid_gravity.reshape(-1)])

    # ------------------------------------------------------------------ state
    @property
    def n_modes(self) -> int:
        """Return the number of retained wet elastic modes k."""
        return int(self.omega.size)

    def initial_state(self) -> State:
        """State at step 0: configured pose and ``initial_velocity``, modes static."""
        c = self.config
        rpy = np.radians(np.asarray(c.initial_rpy_deg, dtype=float))
        q0 = quaternion_from_rpy(*rpy)
        # start in static equilibrium of gravity and buoyancy (no start-up ringing):
        # η₀ = ψᵀ f_g(q₀) / ω², the quasi-static deflection under the initial weight
        eta0 = self.generalized_force(q0, np.zeros(6)) / self.omega ** 2
        return State(step=0, p=np.array(c.initial_position, dtype=float), q=q0,
                     nu=np.array(c.initial_velocity, dtype=float), eta=eta0,
                     eta_dot=np.zeros(self.n_modes))

    def body_wrench(self, wrench: np.ndarray) -> np.ndarray:
        """Generalised force about the origin of a wrench [F, M] applied at the thrust point."""
        F = wrench[:3]
        return np.concatenate([F, wrench[3:] + np.cross(self._rt, F)])

    def output_loads(self, q: np.ndarray, eta: np.ndarray,
                     wrench: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """
        Generalized force ψᵀ f and tip deflection of m states at once.

        ``q`` (m, 4), ``eta`` (m, k), ``wrench`` (m, 6): the modal loads of the commanded
        wrench, gravity and buoyancy at attitude q, and the tip deflection of the retained
        modes plus the quasi-static response of the truncated ones to the same loads
        (mode-acceleration method), so that a steady load gives the exact static
        inertia-relief deflection at any truncation. Every matrix-vector product is a
        stacked matmul, so one row gives the same bits as many. With the compiled stepper,
        the same formula in C (``BlockStepper.output_loads``, every sum left to right).
        """
        fastp = self.compiled
        if fastp is not None and fastp.has_outputs:
            return fastp.output_loads(q, eta, wrench)
        q = np.asarray(q, dtype=float).reshape(-1, 4)
        eta = np.ascontiguousarray(eta, dtype=float).reshape(q.shape[0], -1)
        W3 = np.ascontiguousarray(wrench, dtype=float).reshape(q.shape[0], 6)[:, :, None]
        gen = np.matmul(self.psi_thrust, W3)[:, :, 0]
        tip = np.matmul(self.tip_rows, eta[:, :, None])[:, :, 0] + \
            np.matmul(self.tip_resid_thrust, W3)[:, :, 0]
        g = self.config.gravity_mps2
        if g > 0:
            if q.shape[0] == 1:         # one row (the live node): the same IEEE operations
                x, y, z, w = q[0].tolist()
                mg = -g
                gb = np.array([[[(2 * (x * z - y * w)) * mg], [(2 * (y * z + x * w)) * mg],
                                [(1 - 2 * (x * x + y * y)) * mg]]])
            else:
                x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
                gb = np.empty((q.shape[0], 3, 1))
                gb[:, 0, 0] = 2 * (x * z - y * w)
                gb[:, 1, 0] = 2 * (y * z + x * w)
                gb[:, 2, 0] = 1 - 2 * (x * x + y * y)
                gb *= -g                                       # Rᵀ (0, 0, −g)
            gen = gen + np.matmul(self.psi_gravity, gb)[:, :, 0]
            tip = tip + np.matmul(self.tip_resid_gravity, gb)[:, :, 0]
        return gen, tip

    def generalized_force(self, q: np.ndarray, wrench: np.ndarray) -> np.ndarray:
        """ψᵀ f at attitude q (one state); see :meth:`output_loads`."""
        return self.output_loads(q, np.zeros((1, self.n_modes)), wrench)[0][0]

    def step(self, state: State, wrench: np.ndarray) -> State:
        """
        Advance one step of ``self.dt`` with ``wrench`` held (body frame, thrust point).

        The rigid update does not depend on η, so it goes first; the modal load of gravity
        and buoyancy, which turns with the body during the step, is then held at the mean of
        its start and end values (second order in dt), while the commanded wrench is held
        exactly (the ZOH is exact for it).
        """
        wrench = np.asarray(wrench, dtype=float)
        if self.loads is not None:
            return self._step_loads(state, wrench)
        p, q, nu = rkmk4_step(self.rigid, state.p, state.q, state.nu,
                              self.body_wrench(wrench), self.dt)
        gen = self.psi_thrust @ wrench
        if self.config.gravity_mps2 > 0:
            ming = -self.config.gravity_mps2
            g_body = 0.5 * (rotation_matrix(state.q)[2, :] * ming
                            + rotation_matrix(q)[2, :] * ming)
            gen = gen + self.psi_gravity @ g_body
        eta, eta_dot = self.zoh.step(state.eta, state.eta_dot, gen)
        return State(step=state.step + 1, p=p, q=q, nu=nu, eta=eta, eta_dot=eta_dot)

    def _step_loads(self, state: State, wrench: np.ndarray) -> State:
        """
        :meth:`step` with the manoeuvring loads of :mod:`..loads.vehicle_loads`.

        Scheme. The hydrodynamic rigid loads depend strongly on ν (the drag is the damping
        of the rigid motion, the fins its static stability), so they are evaluated at every
        RKMK4 stage from that stage's rigid velocity and attitude (the current enters
        through Rᵀ v_c), the elastic velocity e = Ψ(x) η̇ held at its step-start value: the
        rigid update stays 4th order in ν for a frozen elastic state. The generalized force
        of the same loads on the modes, ψᵀ P f, is taken at the step-start state (the
        forces of the first stage) and held over the ZOH step, like the commanded wrench.
        This is explicit in η̇: the hydrodynamic modal damping C_h = Yᵀ diag(c) Y (c the
        linearised strip damping, 2 × ½ ρ C_dc D ℓ |v_n| per strip) is applied one step
        late, which is stable while ρ(C_h) dt < 2 (explicit Euler on the damping), and
        accurate while ζ_h ω dt ≪ 1, ζ_h = ψᵀ C_h ψ / (2 ω) the hydrodynamic damping ratio.
        For the shipped bodies ζ_h ≲ 0.1 at a few m/s and ω dt ≤ 0.75 at 1 kHz, so the
        bound holds by an order of magnitude. Gravity and the command are treated as in
        :meth:`step`; the sums are left to right (the C stepper's order).
        """
        L = self.loads
        vc = tuple(float(c) for c in self.config.current_velocity)
        e = L.elastic_velocity(state.eta_dot)[None, :]
        stage = []

        def load(q, nu):
            f, tau = L.wrench(q, nu, e, vc)
            if not stage:
                stage.append(f[0])
            return tau[0].tolist()

        y = state.p.tolist() + state.q.tolist() + state.nu.tolist()
        y = _rkmk4(self.rigid._fast, y, self.body_wrench(wrench).tolist(), self.dt, load)
        p, q, nu = np.array(y[0:3]), np.array(y[3:7]), np.array(y[7:13])
        if stage:
            gen_h = L.generalized_force(stage[0])
        else:                               # invalid start attitude: rkmk4 gave NaN
            gen_h = np.full(self.n_modes, np.nan)
        # ψᵀ P w, left to right (as the C loop), then gravity, then the hydrodynamic loads
        gen = np.cumsum(self.psi_thrust * wrench, axis=1)[:, -1] if self.n_modes else \
            np.zeros(0)
        if self.config.gravity_mps2 > 0:
            ming = -self.config.gravity_mps2
            x0, y0, z0, w0 = state.q
            x1, y1, z1, w1 = y[3:7]
            gb0 = 0.5 * (2.0 * (x0 * z0 - y0 * w0) * ming + 2.0 * (x1 * z1 - y1 * w1) * ming)
            gb1 = 0.5 * (2.0 * (y0 * z0 + x0 * w0) * ming + 2.0 * (y1 * z1 + x1 * w1) * ming)
            gb2 = 0.5 * ((1.0 - 2.0 * (x0 * x0 + y0 * y0)) * ming
                         + (1.0 - 2.0 * (x1 * x1 + y1 * y1)) * ming)
            pg = self.psi_gravity
            gen = gen + ((pg[:, 0] * gb0 + pg[:, 1] * gb1) + pg[:, 2] * gb2)
        gen = gen + gen_h
        eta, eta_dot = self.zoh.step(state.eta, state.eta_dot, gen)
        return State(step=state.step + 1, p=p, q=q, nu=nu, eta=eta, eta_dot=eta_dot)

    def load_terms(self, state: State, wrench: np.ndarray) -> dict[str, np.ndarray]:
        """
        Rigid resultant of each load term at ``state``, for tuning and debugging.

        Returns a mapping of :data:`..loads.vehicle_loads.TERMS` ('buoyancy', 'gravity', 'drag'
        (axial), 'cross_flow', 'hull_lift', 'fins', 'command') to [F, M] (6,): force and
        moment about the origin in the body frame (right-hand side, N and N m), with the
        current of ``self.config`` and ``wrench`` (body frame, thrust point) as the
        command. Terms the body does not have are zeros.
        """
        out = {t: np.zeros(6) for t in TERMS}
        q = np.asarray(state.q, dtype=float)
        qn = q / np.linalg.norm(q)
        W, B = self.rigid._fast[4], self.rigid._fast[5]
        if W != 0.0 or B != 0.0:
            k = rotation_matrix(qn)[2, :]
            out['buoyancy'] = np.concatenate([B * k, B * np.cross(self.rigid.r_b, k)])
            out['gravity'] = np.concatenate([-W * k, -W * np.cross(self.rigid.r_g, k)])
        out['command'] = self.body_wrench(np.asarray(wrench, dtype=float))
        if self.loads is not None:
            L = self.loads
            f = L.point_forces(qn, state.nu, L.elastic_velocity(state.eta_dot),
                               self.config.current_velocity)
            for name, t in zip(('drag', 'cross_flow', 'hull_lift', 'fins'), L.resultants(f)[0]):
                out[name] = t
        return out

    def advance(self, state: State, wrench: np.ndarray, n: int) -> State:
        """``n`` steps with the same held ``wrench`` (the same numbers as n calls of step)."""
        wrench = np.asarray(wrench, dtype=float)
        if self.compiled is not None and n > 0:
            return self.compiled(state, wrench, n)
        for _ in range(n):
            state = self.step(state, wrench)
        return state

    def outputs(self, state: State, wrench: np.ndarray) -> Outputs:
        """
        Return the outputs of ``state``.

        ``wrench`` is the command held over the next step (its generalized force is reported
        with the state, as the input that acts on it).
        """
        # computed with the step that gave the state, else now
        got = self.compiled.outputs_of(state, wrench) if self.compiled is not None else None
        if got is None:
            gen, tip = self.output_loads(state.q, state.eta, wrench)
            got = gen[0], tip[0]
        return Outputs(p=state.p, q=state.q, nu=state.nu, eta=state.eta,
                       eta_dot=state.eta_dot, generalized_force=got[0], tip_deflection=got[1])
