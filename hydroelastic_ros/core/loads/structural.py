"""
Structural state: internal loads at stations and the pose of sensor sections (design §4.2).

Internal loads, by the mode-acceleration method. Cut the body at x_s. The forward part
(x > x_s) is in equilibrium under the external loads on it, its inertial loads and the load
R that the aft part exerts on it across the cut, so

    R = −Σ_fwd [ f − B (T a* + Ψ η̈) ]          (force and moment about (x_s, 0, 0))

with f the external nodal loads, B = M + A the structural plus added mass of the FE model,
T the rigid shapes about the origin, Ψ the retained wet modes and

* a* = (TᵀBT)⁻¹ Tᵀ f, the rigid acceleration field whose resultant balances the external
  loads (inertia relief; the velocity-dependent rigid inertia C(ν)ν is distributed as
  this field, so the cut at the tail sees nothing and at the nose the whole body);
* η̈ = Ψᵀ f − 2ζΩ η̇ − Ω² η, the modal accelerations of the retained modes from their own
  equation with the same loads.

In a steady state (η̈ = 0) R is the inertia-relief internal load of the FE model, whatever
the truncation: the truncated modes carry no acceleration and the static part is exact. The
external loads are the commanded wrench at the thrust point, the weight of the structural
mass and the buoyancy of the wetted volume (when gravity is on), and every distributed
manoeuvring load of :mod:`.vehicle_loads` (strips, hull lift, fins) at the state's velocity.

``Σ_fwd`` of a point load is exact by position (the whole load if it lies forward of the
cut, half if on it). A nodal load (gravity, buoyancy, inertia: products of the consistent
mass matrices) is shared by tributary length: node i stands for the interval between the
midpoints of its two elements, and counts by the fraction of that interval forward of the
cut. For smooth distributed loads this is second-order accurate in the element length, and
it is continuous in x_s.

Sensor sections: the displacement (u, v, w) and section rotation (rx, ry, rz) at a station,
the retained modes plus the static correction of the truncated ones (the formula of the tip
deflection, :meth:`..dynamics.stepper.Stepper.set_tip_station`, with three more rows).

Every matrix is precomputed here; an evaluation of m states is a few stacked matmuls and
elementwise numpy on (m, ·) arrays, so one row gives the same bits as many. Core layer:
numpy only.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from ..dynamics.blas import built_with_one_blas_thread
from ..dynamics.config import check_station
from ..dynamics.fast import BlockStepper
from ..modal.beam import interpolate
from ..modal.dofs import NDOF_NODE, rigid_shapes

__all__ = ['Station', 'StructuralModel', 'StructuralOutputs', 'tributary_weights',
           'cut_operator', 'rotation_vector_quaternion', 'check_stations',
           'default_load_stations', 'decimated', 'MARKER_POINTS']


@dataclass(frozen=True)
class Station:
    """A named body-x station (m, from the origin)."""

    name: str
    x: float


def check_stations(kind: str, names, xs, nodes_x) -> tuple[Station, ...]:
    """
    Validate station names and positions; return the stations.

    ``kind`` names the parameter pair in messages (``load_station`` / ``sensor_station``).
    Refuses lengths that differ, empty or duplicate names, names that are not a topic token
    (letters, digits, underscore, not starting with a digit), non-finite positions and
    positions outside the body (more than 1e-9 m).
    """
    names = [str(n) for n in names]
    xs = [float(v) for v in xs]
    if len(names) != len(xs):
        raise ValueError(f'{kind}_names has {len(names)} entries but {kind}_x has {len(xs)}')
    seen = set()
    out = []
    for n, x in zip(names, xs):
        if not n or not (n[0].isalpha() or n[0] == '_') or \
                not all(c.isalnum() or c == '_' for c in n) or not n.isascii():
            raise ValueError(f'{kind}_names: {n!r} is not a valid topic name token '
                             '(letters, digits, _; not starting with a digit)')
        if n in seen:
            raise ValueError(f'{kind}_names: duplicate name {n!r}')
        seen.add(n)
        if not np.isfinite(x):
            raise ValueError(f'{kind}_x: {n} is {x!r}, expected a finite station (m)')
        out.append(Station(n, check_station(f'{kind}_x ({n})', x, nodes_x)))
    return tuple(out)


def tributary_weights(nodes_x: np.ndarray, x_s: float) -> np.ndarray:
    """
    Fraction of each node's tributary interval that lies forward of the cut x_s.

    Node i stands for [m_{i-1}, m_i], the midpoints of its elements (the end nodes for the
    half elements at the ends). A cut on a node gives it the share of its forward half.
    """
    x = np.asarray(nodes_x, dtype=float)
    mid = 0.5 * (x[1:] + x[:-1])
    lo = np.concatenate([[x[0]], mid])
    hi = np.concatenate([mid, [x[-1]]])
    width = hi - lo
    fwd = np.clip(hi - x_s, 0.0, width)
    w = np.where(width > 0, fwd / np.where(width > 0, width, 1.0), 0.0)
    return w


def cut_operator(nodes_x: np.ndarray, x_s: float) -> np.ndarray:
    """
    Return S (6, 6n): the resultant about (x_s, 0, 0) of the nodal loads forward of x_s.

    ``S @ f`` is [Σ F, Σ (r − r_s) × F + M] over the nodes, each weighted by
    :func:`tributary_weights`.
    """
    x = np.asarray(nodes_x, dtype=float)
    w = np.repeat(tributary_weights(x, x_s), NDOF_NODE)
    return (rigid_shapes(x, x_s) * w[:, None]).T


def _resultant_rows(px: np.ndarray, pz: float, dirs: np.ndarray, origin_x: float) -> np.ndarray:
    """(6, np) resultant about (origin_x, 0, 0) of unit forces ``dirs`` (np, 3) at (px, 0, pz)."""
    r = np.column_stack([px - origin_x, np.zeros_like(px), np.full_like(px, pz)])
    return np.vstack([dirs.T, np.cross(r, dirs).T])


def _heaviside(px: np.ndarray, x_s: float, ends: tuple[float, float]) -> np.ndarray:
    """
    1 forward of the cut, ½ on it (within 1e-12 m), 0 aft.

    A cut on an end of the body is just inside it: at the tail everything is forward of it,
    at the nose nothing.
    """
    if x_s <= ends[0]:
        return np.ones_like(px)
    if x_s >= ends[1]:
        return np.zeros_like(px)
    return np.where(np.abs(px - x_s) <= 1e-12, 0.5, (px > x_s).astype(float))


def _wrench_transport(r: np.ndarray) -> np.ndarray:
    """(6, 6) that moves a wrench [F, M] applied at r to its resultant about the reference."""
    E = np.eye(6)
    E[3:, :3] = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
    return E


def rotation_vector_quaternion(rv: np.ndarray) -> np.ndarray:
    """Quaternions [x, y, z, w] (m, 4) of rotation vectors ``rv`` (m, 3): exp(½ rv)."""
    rv = np.asarray(rv, dtype=float)
    th = np.sqrt(np.sum(rv * rv, axis=1))
    half = 0.5 * np.sinc(th / (2 * np.pi))           # sin(θ/2)/θ, 1/2 at θ = 0
    return np.column_stack([rv * half[:, None], np.cos(0.5 * th)])


def stress_factors(x, stations, props, section_radius_m, youngs_modulus_pa):
    """
    Return (n_station, 2) [E r_o / EI_y, E r_o / EI_z] of the element under each station.

    So that σ = sqrt((M_y f_y)² + (M_z f_z)²) is the outer-fibre bending stress; None without
    section data.
    """
    if section_radius_m is None or youngs_modulus_pa is None:
        return None
    r = np.broadcast_to(np.asarray(section_radius_m, dtype=float), (x.size - 1,))
    E = np.broadcast_to(np.asarray(youngs_modulus_pa, dtype=float), (x.size - 1,))
    e = np.array([min(max(int(np.searchsorted(x, s.x, side='right')) - 1, 0), x.size - 2)
                  for s in stations])
    # σ = E r_o sqrt((M_y/EI_y)² + (M_z/EI_z)²)
    return np.column_stack([E[e] * r[e] / props.EIy[e], E[e] * r[e] / props.EIz[e]])


def outer_fibre_stress(loads: np.ndarray, factor) -> np.ndarray:
    """(m, n_station) outer-fibre bending stress of station loads (m, n, 6); NaN without data."""
    if factor is None:
        return np.full(loads.shape[:2], np.nan)
    ky = loads[:, :, 4] * factor[None, :, 0]
    kz = loads[:, :, 5] * factor[None, :, 1]
    return np.sqrt(ky * ky + kz * kz)


def section_rows(x, stations, beam_model, props, components) -> list:
    """Per station the rows of (u, v, w, rx, ry, rz)[components] over the FE DOFs."""
    f = interpolate(x, np.array([s.x for s in stations]), beam_model, props)
    return [np.vstack([f[d][i] for d in ('u', 'v', 'w', 'rx', 'ry', 'rz')])[list(components)]
            for i in range(len(stations))]


class StructuralModel:
    """
    Station-load and sensor-section tables of one stepper.

    Parameters
    ----------
    stepper : Stepper
        Its basis, retained modes, damping, thrust point, gravity setting and vehicle loads.
    load_stations, sensor_stations : sequence of Station
        Already checked (:func:`check_stations`).
    section_radius_m : ndarray (n_elem,), optional
        Outer radius of each element's section, for the bending stress.
    youngs_modulus_pa : float or ndarray (n_elem,), optional
        With the radius: σ = E r_o |κ|, κ = M / EI (the outer-fibre bending stress M r / I).

    """

    @built_with_one_blas_thread
    def __init__(self, stepper, load_stations=(), sensor_stations=(), *,
                 section_radius_m=None, youngs_modulus_pa=None,
                 load_components=(0, 1, 2, 3, 4, 5), sensor_components=(0, 1, 2, 3, 4, 5)
                 ) -> None:
        st = stepper
        b = st.basis
        x = np.asarray(b.nodes_x, dtype=float)
        self.nodes_x = x
        self.load_stations = tuple(load_stations)
        self.sensor_stations = tuple(sensor_stations)
        psi, omega, zeta = st.psi, st.omega, st.zeta
        k = psi.shape[1]
        self.k = k
        self.gravity = st.config.gravity_mps2 > 0
        self.hydro = st.loads
        fastp = st.compiled
        # the compiled load-point forces when the compiled stepper runs (pure Python: numpy)
        self._fast = fastp if isinstance(fastp, BlockStepper) and fastp.has_point_forces \
            else None
        n_h = 0 if st.loads is None else st.loads.n_rows
        self.n_h = n_h
        # ------------------------------------------------------------ internal loads
        B = b.mass_matrix + b.added_mass_matrix
        T0 = rigid_shapes(x, 0.0)
        Minv = np.linalg.inv(T0.T @ B @ T0)
        rt = np.array([st.thrust_x, 0.0, 0.0])
        Et0 = _wrench_transport(rt)
        if self.gravity:
            from ..modal.beam import distributed_mass_matrix
            Mrho = distributed_mass_matrix(x, b.displaced_line_density, b.beam_model, b.props)
            Fg = (b.mass_matrix - Mrho) @ T0[:, :3]                       # (6n, 3)
        if n_h:
            L = st.loads
            m = L.m
            px = np.concatenate([L.strip_x] * 3 + [np.full(3, L.xh)]
                                + [np.full(3, fn[0]) for fn in L.fins])
            dirs = np.vstack([np.tile([1.0, 0.0, 0.0], (m, 1)), np.tile([0.0, 1.0, 0.0], (m, 1)),
                              np.tile([0.0, 0.0, 1.0], (m, 1))]
                             + [np.eye(3)] * (1 + L.n_fins))
            G0 = _resultant_rows(px, L.za, dirs, 0.0)                      # (6, n_h)
        ends = (float(x[0]), float(x[-1]))
        blocks = []
        for s in self.load_stations:
            S = cut_operator(x, s.x)
            C = S @ B
            X = C @ T0 @ Minv                                             # (6, 6)
            Y = C @ psi                                                   # (6, k)
            Ets = _wrench_transport(rt - np.array([s.x, 0.0, 0.0]))
            Aw = -_heaviside(np.array([st.thrust_x]), s.x, ends)[0] * Ets + X @ Et0 + \
                Y @ st.psi_thrust
            Ag = (-(S @ Fg) + X @ (T0.T @ Fg) + Y @ st.psi_gravity if self.gravity
                  else np.zeros((6, 3)))
            if n_h:
                Gs = _resultant_rows(px, L.za, dirs, s.x) * _heaviside(px, s.x, ends)[None, :]
                Ah = -Gs + X @ G0 + Y @ L.rows.T
            else:
                Ah = np.zeros((6, 0))
            Ae = -Y * omega ** 2
            Ad = -Y * (2 * zeta * omega)
            blocks.append(np.hstack([Aw, Ag, Ah, Ae, Ad])[list(load_components)])
        nz = 6 + 3 + n_h + 2 * k
        self.load_matrix = (np.ascontiguousarray(np.vstack(blocks)) if blocks
                            else np.zeros((0, nz)))
        self.load_components = tuple(load_components)
        self.sensor_components = tuple(sensor_components)
        # ------------------------------------------------------------ stress
        self.stress_factor = None
        if self.load_stations and self.load_components == (0, 1, 2, 3, 4, 5):
            self.stress_factor = stress_factors(x, self.load_stations, b.props,
                                                section_radius_m, youngs_modulus_pa)
        # ------------------------------------------------------------ sensor sections
        rows = []
        if self.sensor_stations:
            for N in section_rows(x, self.sensor_stations, b.beam_model, b.props,
                                  sensor_components):
                Rg = N @ st._resid[:, 6:] if self.gravity else np.zeros((N.shape[0], 3))
                rows.append(np.hstack([N @ st._resid[:, :6], Rg, N @ psi]))
        self.sensor_matrix = (np.ascontiguousarray(np.vstack(rows)) if rows
                              else np.zeros((0, 9 + k)))
        self.sensor_x = np.array([s.x for s in self.sensor_stations], dtype=float)

    # ------------------------------------------------------------------ evaluation
    @staticmethod
    def gravity_body(q: np.ndarray, g: float) -> np.ndarray:
        """Rᵀ(q)(0, 0, −g) of m quaternions (m, 3); the formula of the stepper's outputs."""
        if q.shape[0] == 1:             # one row (the live node): the same IEEE operations
            x, y, z, w = q[0].tolist()
            mg = -g
            return np.array([[(2 * (x * z - y * w)) * mg, (2 * (y * z + x * w)) * mg,
                              (1 - 2 * (x * x + y * y)) * mg]])
        x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
        gb = np.empty((q.shape[0], 3))
        gb[:, 0] = 2 * (x * z - y * w)
        gb[:, 1] = 2 * (y * z + x * w)
        gb[:, 2] = 1 - 2 * (x * x + y * y)
        gb *= -g
        return gb

    def hydro_forces(self, q: np.ndarray, nu: np.ndarray, eta_dot: np.ndarray,
                     vc) -> np.ndarray:
        """
        Load-point forces (m, n_rows) of m states (rows of q, nu, η̇).

        :meth:`.vehicle_loads.VehicleLoads.point_forces`, the elastic velocities summed left
        to right; in C when the compiled stepper runs
        (:meth:`..dynamics.fast.BlockStepper.point_forces`, row by row, the same bits). A row gives
        the same bits alone or among many, so the node and the replay agree.
        """
        if self._fast is not None:
            return self._fast.point_forces(q, nu, eta_dot, vc)
        L = self.hydro
        return L.point_forces(q, nu, L.elastic_velocity(eta_dot), vc)

    def evaluate(self, q, nu, eta, eta_dot, wrench, *, gravity_mps2: float,
                 current=(0.0, 0.0, 0.0)) -> dict[str, np.ndarray]:
        """
        Station loads and sensor sections of m states.

        Returns ``loads`` (m, n_load, 6): [F, M] that the part aft of each load station
        exerts on the part forward of it, about the station on the axis, in ``base_link``;
        ``stress`` (m, n_load): the outer-fibre bending stress (Pa; NaN without section
        data); ``sensor`` (m, n_sensor, 6): displacement (u, v, w) and section rotation
        (rx, ry, rz) of each sensor section.
        """
        q = np.asarray(q, dtype=float).reshape(-1, 4)
        mrow = q.shape[0]
        nu = np.asarray(nu, dtype=float).reshape(mrow, 6)
        eta = np.asarray(eta, dtype=float).reshape(mrow, self.k)
        eta_dot = np.asarray(eta_dot, dtype=float).reshape(mrow, self.k)
        W = np.asarray(wrench, dtype=float).reshape(mrow, 6)
        gb = (self.gravity_body(q, gravity_mps2) if self.gravity else np.zeros((mrow, 3)))
        res = {}
        nl, ns = len(self.load_stations), len(self.sensor_stations)
        if nl:
            fh = (self.hydro_forces(q, nu, eta_dot, current) if self.n_h
                  else np.zeros((mrow, 0)))
            z = np.concatenate([W, gb, fh, eta, eta_dot], axis=1)
            loads = np.matmul(self.load_matrix, z[:, :, None])[:, :, 0].reshape(mrow, nl, -1)
            res['loads'] = loads
            res['stress'] = outer_fibre_stress(loads, self.stress_factor)
        else:
            res['loads'] = np.zeros((mrow, 0, len(self.load_components)))
            res['stress'] = np.zeros((mrow, 0))
        if ns:
            z = np.concatenate([W, gb, eta], axis=1)
            res['sensor'] = np.matmul(self.sensor_matrix,
                                      z[:, :, None])[:, :, 0].reshape(mrow, ns, -1)
        else:
            res['sensor'] = np.zeros((mrow, 0, len(self.sensor_components)))
        return res

    def sensor_poses(self, sensor: np.ndarray) -> np.ndarray:
        """(m, n_sensor, 7) poses [x, y, z, qx, qy, qz, qw] in ``base_link`` of sections."""
        m, ns = sensor.shape[:2]
        if ns == 0:
            return np.zeros((m, 0, 7))
        pos = sensor[:, :, :3].copy()
        pos[:, :, 0] += self.sensor_x[None, :]
        quat = rotation_vector_quaternion(sensor[:, :, 3:].reshape(-1, 3)).reshape(m, ns, 4)
        return np.concatenate([pos, quat], axis=2)


# ---------------------------------------------------------------------- the published set
MARKER_POINTS = 33          # points of the deformed axis in body_markers, tail to nose


def default_load_stations(basis) -> tuple[Station, ...]:
    """
    Return the default load stations: midship, the quarter lengths and the fin root.

    ``midship`` at the centre of the length, ``quarter_aft`` / ``quarter_fwd`` at a quarter
    of the length from the tail / nose, and ``fin_root`` at the fins' station (the first
    fin's, when the body has fins).
    """
    x0, x1 = float(basis.x_tail_m), float(basis.x_nose_m)
    L = x1 - x0
    out = [Station('midship', x0 + 0.5 * L), Station('quarter_aft', x0 + 0.25 * L),
           Station('quarter_fwd', x0 + 0.75 * L)]
    hydro = basis.hydrodynamics
    if hydro is not None and hydro.fins:
        out.append(Station('fin_root', min(max(float(hydro.fins[0].x_m), x0), x1)))
    return tuple(out)


def decimated(steps, spp: int, ratio: float) -> np.ndarray:
    """
    Mask of the steps that are the first publish step of a period of a slower rate.

    ``ratio`` = rate / publish rate ≤ 1. Publish step j = k / spp (steps off the publish
    grid never count) is chosen when ⌊j·ratio⌋ > ⌊(j − 1)·ratio⌋, so step 0 and then the
    first publish step of every period: the rate on average, a jitter of one publish period.
    """
    k = np.asarray(steps, dtype=np.int64)
    j = k // spp
    on = (k % spp) == 0
    eps = 1e-9
    return on & (np.floor(j * ratio + eps) > np.floor((j - 1) * ratio + eps))


def _decimated_one(k: int, spp: int, ratio: float) -> bool:
    """:func:`decimated` of one step, in Python floats (the same IEEE operations)."""
    if k % spp:
        return False
    j = k // spp
    return math.floor(j * ratio + 1e-9) > math.floor((j - 1) * ratio + 1e-9)


class StructuralOutputs:
    """
    What the node and the replay publish about the structure, from one configuration.

    ``loads/<station>`` and ``sensor/<station>`` at ``structural_rate_hz``, ``body_markers``
    at ``marker_rate_hz``: on the first publish step of each period of that rate
    (:func:`decimated`, a function of the step index, so the live node and the replay pick
    the same steps). Station parameters are checked here (``ValueError`` naming the
    parameter).
    """

    MODEL = StructuralModel      # the model of the stations and of the marker points

    def __init__(self, stepper, *, section_radius_m=None, youngs_modulus_pa=None) -> None:
        cfg = stepper.config
        b = stepper.basis
        x = np.asarray(b.nodes_x, dtype=float)
        if cfg.load_station_names or cfg.load_station_x:
            loads = check_stations('load_station', cfg.load_station_names, cfg.load_station_x,
                                   x)
        else:
            loads = default_load_stations(b)
        sensors = check_stations('sensor_station', cfg.sensor_station_names,
                                 cfg.sensor_station_x, x)
        self.stepper = stepper
        self.model = self.MODEL(stepper, loads, sensors, section_radius_m=section_radius_m,
                                youngs_modulus_pa=youngs_modulus_pa)
        self.load_names = tuple(s.name for s in loads)
        self.sensor_names = tuple(s.name for s in sensors)
        self.spp = cfg.steps_per_publish
        self.structural_ratio = cfg.structural_rate_hz / cfg.publish_rate_hz
        self.marker_ratio = cfg.marker_rate_hz / cfg.publish_rate_hz
        # body_markers: bending moments and displacements at points along the axis
        xm = np.linspace(x[0], x[-1], MARKER_POINTS)
        pts = tuple(Station(f'm{i}', float(v)) for i, v in enumerate(xm))
        self.marker_x = xm
        self.markers = self.MODEL(stepper, pts, pts, load_components=(4, 5),
                                  sensor_components=(0, 1, 2))
        if section_radius_m is not None:
            r = np.asarray(section_radius_m, dtype=float)
            e = np.clip(np.searchsorted(x, xm, side='right') - 1, 0, x.size - 2)
            self.marker_radius = r[e]
        else:
            self.marker_radius = None
        self.deflection_scale = float(cfg.deflection_scale)

    def is_structural_step(self, k: int) -> bool:
        """One step of :meth:`structural_steps` (plain Python, the same arithmetic)."""
        return _decimated_one(k, self.spp, self.structural_ratio)

    def is_marker_step(self, k: int) -> bool:
        """One step of :meth:`marker_steps`."""
        return _decimated_one(k, self.spp, self.marker_ratio)

    def structural_steps(self, steps) -> np.ndarray:
        """Mask of the output steps (int array) that carry loads/ and sensor/."""
        return decimated(steps, self.spp, self.structural_ratio)

    def marker_steps(self, steps) -> np.ndarray:
        """Mask of the output steps (int array) that carry body_markers."""
        return decimated(steps, self.spp, self.marker_ratio)

    def evaluate(self, q, nu, eta, eta_dot, wrench, *, p=None) -> dict[str, np.ndarray]:
        """
        Station loads (m, n_load, 6), stress (m, n_load) and sensor poses (m, n_sensor, 7).

        See :meth:`StructuralModel.evaluate`; poses are [x, y, z, qx, qy, qz, qw] in
        ``base_link`` (:meth:`StructuralModel.sensor_poses`). ``p`` (the positions) is not
        needed on a single basis (a family run's outputs use it).
        """
        cfg = self.stepper.config
        out = self.model.evaluate(q, nu, eta, eta_dot, wrench, gravity_mps2=cfg.gravity_mps2,
                                  current=cfg.current_velocity)
        out['poses'] = self.model.sensor_poses(out['sensor'])
        return out

    def marker_geometry(self, q, nu, eta, eta_dot, wrench, *, p=None) -> dict[str, np.ndarray]:
        """
        Deformed axis and |bending moment| at :data:`MARKER_POINTS` points, for m states.

        ``points`` (m, P, 3): (x + s u, s v, s w) in ``base_link`` with s the deflection
        scale; ``moment`` (m, P): |M| = √(M_y² + M_z²) (N m); ``colors`` (m, P, 4) RGBA in
        [0, 1]: blue at zero to red at the largest |M| of the frame.
        """
        cfg = self.stepper.config
        o = self.markers.evaluate(q, nu, eta, eta_dot, wrench, gravity_mps2=cfg.gravity_mps2,
                                  current=cfg.current_velocity)
        return self._marker_arrays(o)

    def _marker_arrays(self, o: dict) -> dict[str, np.ndarray]:
        """Points, |M| and colours of the markers' model outputs ``o``."""
        d = o['sensor'] * self.deflection_scale
        pts = d.copy()
        pts[:, :, 0] += self.marker_x[None, :]
        mom = np.sqrt(o['loads'][:, :, 0] ** 2 + o['loads'][:, :, 1] ** 2)
        top = mom.max(axis=1, keepdims=True) if mom.shape[1] else np.zeros((mom.shape[0], 1))
        t = np.where(top > 0, mom / np.where(top > 0, top, 1.0), 0.0)
        colors = np.stack([t, 0.25 * (1 - t), 1 - t, np.ones_like(t)], axis=2)
        return {'points': pts, 'moment': mom, 'colors': colors}

    def outline(self) -> np.ndarray:
        """
        Return the undeformed hull profile in the x–z plane, (P', 3) in ``base_link``.

        Upper profile tail → nose, then the lower one back (closed); the axis alone without
        section data.
        """
        x = self.marker_x
        if self.marker_radius is None:
            return np.column_stack([x[[0, -1]], np.zeros(2), np.zeros(2)])
        r = self.marker_radius
        up = np.column_stack([x, np.zeros_like(x), r])
        lo = np.column_stack([x[::-1], np.zeros_like(x), -r[::-1]])
        return np.vstack([[x[0], 0.0, 0.0], up, [x[-1], 0.0, 0.0], lo, [x[0], 0.0, 0.0]])
