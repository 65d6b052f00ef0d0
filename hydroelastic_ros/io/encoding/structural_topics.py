"""
The structural topics of one run, encoded from output rows: shared by the node and the replay.

:class:`StructuralTopics` turns the outputs of output steps (as arrays, one row per step:
the fields of :class:`~hydroelastic_ros.core.dynamics.runner.Collected`) into CDR blocks per topic
(:mod:`.structural_msgs`): ``/tf`` on every output step, ``loads/<station>`` and
``sensor/<station>`` on the steps of ``structural_rate_hz``, ``body_markers`` on those of
``marker_rate_hz`` (:class:`~hydroelastic_ros.core.loads.structural.StructuralOutputs`). The live
node passes one row at a time and the replay a window of rows; the numbers are the same bits
either way, so a replay reproduces the live topics. On a basis-family run (an
:class:`~hydroelastic_ros.core.exit.exit_stepper.ExitStepper`) the numbers come from
:class:`~hydroelastic_ros.core.exit.exit_structural.FamilyStructuralOutputs` (the wetted fraction
of each row's pose; doc/exit.md §6), with the same topics and parameters.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .cdr_fast import WrenchEncoder
from .structural_msgs import (load_topic, LOAD_TYPE, MARKER_TOPIC, MARKER_TYPE,
                              MarkerEncoder, PoseEncoder, sensor_topic, SENSOR_TYPE, TF_TOPIC,
                              TF_TYPE, TfEncoder)
from ..files.structure import section_stress_data
from ...core.exit.exit_structural import FamilyStructuralOutputs
from ...core.loads.structural import MARKER_POINTS, StructuralOutputs

__all__ = ['StructuralTopics', 'Block', 'STRESS_BATCH']

# station rows whose loads nobody takes are kept and evaluated this many at a time, only for
# the stress of /diagnostics: one evaluation of a row costs about as much as one of 25 after
# the stepping thread's sleep (a batch gives the same bits as its rows one at a time)
STRESS_BATCH = 25


@dataclass(frozen=True)
class Block:
    """Pre-encoded messages of some topics on some rows: ``datas[j]`` (N, L_j) per topic."""

    topics: tuple[str, ...]
    datas: tuple[np.ndarray, ...]
    t_ns: np.ndarray
    stress: np.ndarray | None = None     # (N, n_load) outer-fibre stress, Pa (station rows)


class StructuralTopics:
    """
    Encoders and decimation of the structural topics of one stepper and configuration.

    Raises ``ValueError`` naming the parameter for bad station parameters.
    """

    def __init__(self, stepper, *, world: str, body: str) -> None:
        r, E = section_stress_data(stepper.basis)
        family = hasattr(stepper, 'family')            # an ExitStepper (core/exit/exit_stepper.py)
        self.outputs = (FamilyStructuralOutputs if family else StructuralOutputs)(
            stepper, section_radius_m=r, youngs_modulus_pa=E)
        self.has_stress = self.outputs.model.stress_factor is not None
        L = float(stepper.basis.length_m)
        self.load_encoder = WrenchEncoder(body)
        self.pose_encoder = PoseEncoder(body)
        self.marker_encoder = MarkerEncoder(body, MARKER_POINTS, self.outputs.outline(),
                                            line_width=max(0.005, 0.01 * L))
        self.tf_encoder = TfEncoder(world, body)
        self.load_names = self.outputs.load_names
        self.sensor_names = self.outputs.sensor_names
        self.station_topics = (tuple(load_topic(n) for n in self.load_names)
                               + tuple(sensor_topic(n) for n in self.sensor_names))
        self._last_stress: dict[str, float] = {}
        self._peak_stress: dict[str, float] = {n: 0.0 for n in self.load_names}
        self._stress_rows: list[tuple] = []      # (p, q, nu, eta, eta_dot, wrench) pending

    def topics(self) -> list[tuple[str, str]]:
        """(topic, type) of every structural topic; relative names except ``/tf``."""
        return ([(load_topic(n), LOAD_TYPE) for n in self.load_names]
                + [(sensor_topic(n), SENSOR_TYPE) for n in self.sensor_names]
                + [(MARKER_TOPIC, MARKER_TYPE), (TF_TOPIC, TF_TYPE)])

    @property
    def deflection_scale(self) -> float:
        """Exaggeration of the deflection in ``body_markers`` (:meth:`set_deflection_scale`)."""
        return self.outputs.deflection_scale

    def set_deflection_scale(self, value: float) -> None:
        """Set the exaggeration of the deflection in ``body_markers`` (from the next marker)."""
        self.outputs.deflection_scale = float(value)

    @property
    def last_stress(self) -> dict[str, float]:
        """Outer-fibre bending stress per load station at the last station step, Pa."""
        self.settle_stress()
        return self._last_stress

    @property
    def peak_stress(self) -> dict[str, float]:
        """Largest outer-fibre bending stress per load station so far, Pa."""
        self.settle_stress()
        return self._peak_stress

    def settle_stress(self) -> None:
        """Evaluate the station rows kept by :meth:`encode_one` (one batch, in time order)."""
        rows, self._stress_rows = self._stress_rows, []
        if rows:
            p, q, nu, eta, eta_dot, wrench = (np.stack(c) for c in zip(*rows))
            self._stations(q, nu, eta, eta_dot, wrench, p=p)

    def encode_one(self, k: int, t_ns: int, p, q, nu, eta, eta_dot, wrench,
                   want=None) -> list[tuple[str, bytes]]:
        """
        (topic, bytes) of one output step: the messages :meth:`encode` gives for that row.

        The live node's path: ``/tf`` on every step, the station topics and the markers on
        their steps, each message packed on its own (the same arrays and bits as a window
        of the replay). ``want`` (a mapping topic → bool, None: all) leaves out the topics
        that nobody takes. The station rows of a step whose station topics nobody takes are
        kept and evaluated :data:`STRESS_BATCH` at a time, or when :attr:`last_stress` or
        :attr:`peak_stress` is read, so the stress is the same as if they were evaluated
        on their steps.
        """
        out = []
        if want is None or want.get(TF_TOPIC, False):
            out.append((TF_TOPIC, self.tf_encoder.encode(t_ns, p, q)))
        o = self.outputs
        do_s = bool(self.station_topics) and o.is_structural_step(k)
        do_m = o.is_marker_step(k) and (want is None or want.get(MARKER_TOPIC, False))
        if do_s and want is not None and \
                not any(want.get(t, False) for t in self.station_topics):
            if self.has_stress and self.load_names:
                # only the stress needs these rows: later, in a batch (the states are not
                # changed in place: a new array per step)
                self._stress_rows.append((p, q, nu, eta, eta_dot,
                                          np.asarray(wrench, dtype=float)))
                if len(self._stress_rows) >= STRESS_BATCH:
                    self.settle_stress()
            do_s = False
        if not (do_s or do_m):
            return out
        rows = (q[None], nu[None], eta[None], eta_dot[None],
                np.asarray(wrench, dtype=float)[None])
        pr = np.asarray(p, dtype=float)[None]
        t = np.array([t_ns], dtype=np.int64)
        if do_s:
            loads, poses, _ = self._stations(*rows, p=pr)
            topics = self.station_topics
            for i in range(len(self.load_names)):
                if want is None or want.get(topics[i], False):
                    out.append((topics[i], self.load_encoder.encode(t_ns, loads[0, i])))
            nl = len(self.load_names)
            for i in range(len(self.sensor_names)):
                if want is None or want.get(topics[nl + i], False):
                    out.append((topics[nl + i],
                                self.pose_encoder.encode_many(t, poses[:, i])[0].tobytes()))
        if do_m:
            out.append((MARKER_TOPIC, self._markers(t, *rows, p=pr)[0].tobytes()))
        return out

    def _stations(self, q, nu, eta, eta_dot, wrench, *, p, track: bool = True):
        ev = self.outputs.evaluate(q, nu, eta, eta_dot, wrench, p=p)
        stress = ev['stress'] if self.has_stress and self.load_names else None
        if track and stress is not None:
            self.note_stress(stress)
        return ev['loads'], ev['poses'], stress

    def note_stress(self, stress) -> None:
        """
        Take stress rows (m, n_load), in time order, into the last and the peak stress.

        ``encode(track=False)`` leaves this to the caller: the live node's lookahead notes a
        row when it publishes it, so that a row computed ahead and then recomputed (after a
        command) never counts.
        """
        self.settle_stress()          # the rows kept before these first
        st = np.asarray(stress, dtype=float).reshape(-1, len(self.load_names))
        if not st.shape[0]:
            return
        last, tops = st[-1].tolist(), st.max(axis=0).tolist()
        for i, n in enumerate(self.load_names):
            self._last_stress[n] = last[i]
            if tops[i] > self._peak_stress[n]:
                self._peak_stress[n] = tops[i]

    def _markers(self, t, q, nu, eta, eta_dot, wrench, *, p) -> np.ndarray:
        g = self.outputs.marker_geometry(q, nu, eta, eta_dot, wrench, p=p)
        return self.marker_encoder.encode_many(t, g['points'], g['colors'])

    def encode(self, steps, t_ns, p, q, nu, eta, eta_dot, wrench, want=None,
               track: bool = True) -> list[Block]:
        """
        Blocks of the rows given (arrays, one row per output step), in topic order.

        ``/tf`` for every row; the station topics for the rows of ``structural_rate_hz``;
        ``body_markers`` for those of ``marker_rate_hz``. ``want`` (a mapping topic → bool,
        None: all) leaves out ``/tf`` and the markers when nobody takes them (the stations are
        always evaluated: their stress is in /diagnostics); a block then may hold fewer
        topics, and the first block is ``/tf``'s only if it is wanted. With ``track`` the
        stress updates :attr:`last_stress` and :attr:`peak_stress` (outer-fibre bending stress
        per load station, Pa); without, the station block carries it for :meth:`note_stress`.
        """
        o = self.outputs
        steps = np.asarray(steps, dtype=np.int64)
        t_ns = np.asarray(t_ns, dtype=np.int64)
        out = []
        if want is None or want.get(TF_TOPIC, False):
            out.append(Block((TF_TOPIC,), (self.tf_encoder.encode_many(t_ns, p, q),), t_ns))
        sel = np.flatnonzero(o.structural_steps(steps))
        if sel.size and self.station_topics:
            loads, poses, stress = self._stations(q[sel], nu[sel], eta[sel], eta_dot[sel],
                                                  wrench[sel], p=p[sel], track=track)
            ts = t_ns[sel]
            datas = [self.load_encoder.encode_many(ts, loads[:, i])
                     for i in range(len(self.load_names))]
            datas += [self.pose_encoder.encode_many(ts, poses[:, i])
                      for i in range(len(self.sensor_names))]
            out.append(Block(self.station_topics, tuple(datas), ts,
                             None if track else stress))
        sel = np.flatnonzero(o.marker_steps(steps))
        if sel.size and (want is None or want.get(MARKER_TOPIC, False)):
            raw = self._markers(t_ns[sel], q[sel], nu[sel], eta[sel], eta_dot[sel], wrench[sel],
                                p=p[sel])
            out.append(Block((MARKER_TOPIC,), (raw,), t_ns[sel]))
        return out
