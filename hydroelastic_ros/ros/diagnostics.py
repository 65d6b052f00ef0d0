"""
The node's /diagnostics status, once a second (doc/design.md §5, the keys users read).

:class:`Diagnostics` takes a consistent snapshot between two steps (the caller holds the
loop paused) of the loop's counters (:mod:`.loop`), the output sink's (:mod:`.outputs`),
the structural state's and the runner's, and turns it into one ``DiagnosticStatus``: OK
while running, WARN for a command timeout, rejected commands, a refused parameter or a body
above the free surface, ERROR after a non-finite reset in the window.
"""
from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
import numpy as np

__all__ = ['Diagnostics']


class Diagnostics:
    """The diagnostics of one node (``node``: its loop, sink, basis, stepper and config)."""

    def __init__(self, node):
        self.node = node
        self.name = f'{node.get_fully_qualified_name()}: structural state'
        self.window = self._window_start()

    def _window_start(self) -> dict:
        n = self.node
        r = n.loop.runner
        return {'wall': time.monotonic(),
                'step_time_ns': r.t_of(r.state.step) if r is not None else None,
                'epoch': r.epoch if r is not None else 0,
                'rejected': r.policy.stats.rejected if r is not None else 0,
                'refusals': n.parameter_refusals}

    def status(self) -> DiagnosticStatus:
        """Return the status of the window since the last call (the loop paused)."""
        n = self.node
        r = n.loop.runner
        win, self.window = self.window, self._window_start()
        tick_max, n.loop.tick_work_max_s = n.loop.tick_work_max_s, 0.0
        status = DiagnosticStatus(name=self.name, hardware_id=n.basis.identity)
        if r is None:
            status.level = DiagnosticStatus.WARN
            status.message = 'waiting for /clock'
            kv = [('clock', 'sim')]     # never an empty array: see serialize_message's bug
        else:
            kv = self._values(win, tick_max)
            problems = []
            level = DiagnosticStatus.OK
            if n.loop.error_in_window:
                n.loop.error_in_window = False
                level = DiagnosticStatus.ERROR
                problems.append('state went non-finite: reset')
            if r.policy.timed_out:
                problems.append('command timed out: zero wrench')
            if n.exit_topics is not None:        # the wetted fraction (io/encoding/exit_topics.py)
                exit_kv, exit_problems = n.exit_topics.diagnostic_values(r.state)
                kv += exit_kv
                problems += exit_problems
            elif n.basis.wetted_fraction >= 1.0 and r.state.p[2] > n.cfg.free_surface_z:
                # the free surface is free_surface_z (default 0, doc/design.md §2); this basis
                # is fully submerged
                problems.append('body origin above the free surface: the submerged basis '
                                'no longer applies')
            if n.parameter_refusals != win.get('refusals', n.parameter_refusals):
                problems.append(n.parameter_refusal)
            new_rej = r.policy.stats.rejected - win['rejected']
            if new_rej > 0:
                problems.append(f'{new_rej} commands rejected')
            if level == DiagnosticStatus.OK and problems:
                level = DiagnosticStatus.WARN
            status.level = level
            status.message = '; '.join(problems) if problems else 'running'
        status.values = [KeyValue(key=k, value=v) for k, v in kv]
        return status

    def _values(self, win: dict, tick_max: float) -> list[tuple[str, str]]:
        n = self.node
        loop, sink = n.loop, n.sink
        r = loop.runner
        wall = self.window['wall'] - win['wall']
        sim = (self.window['step_time_ns'] - win['step_time_ns']) * 1e-9 \
            if win['step_time_ns'] is not None and win['epoch'] == r.epoch else float('nan')
        rtf = sim / wall if wall > 0 else float('nan')
        t_k = r.t_of(r.state.step)
        age = r.policy.age((r.state.step * r.dt_ns) * 1e-9)
        lat = list(sink.latency_s)
        counts = loop.command_counts()
        st = r.policy.stats
        native = loop.kind == 'native'
        return [('real_time_factor', f'{rtf:.4f}'), ('step', str(r.state.step)),
                ('step_time_s', f'{t_k * 1e-9:.6f}'),
                ('reset_epoch', str(r.epoch)), ('epoch_start_ns', str(r.epoch_t_ns)),
                ('steps_total', str(loop.steps_total)), ('ticks', str(loop.ticks)),
                ('tick_overruns', str(loop.tick_overruns)),
                ('step_overruns', str(loop.step_overruns)),
                ('deadline_misses', str(sink.deadline_misses)),
                ('tick_work_max_ms', f'{tick_max * 1e3:.3f}'),
                ('publishes', str(sink.publishes)),
                ('command_age_s', 'none' if age is None else f'{age:.4f}'),
                ('command_timed_out', str(r.policy.timed_out).lower()),
                *((k, str(counts[k])) for k in (
                    'commands_received', 'commands_superseded', 'commands_accepted',
                    'commands_clamped', 'commands_rejected_nonfinite', 'commands_rejected_frame',
                    'commands_malformed', 'commands_dropped')),
                ('command_timeouts', str(st.timeouts)),
                # receipt to publish; 'none' before the first command's effect
                ('latency_p99_ms', f'{np.percentile(lat, 99) * 1e3:.3f}' if lat else 'none'),
                ('latency_samples', str(len(lat))),
                ('latency_max_ms', f'{max(lat) * 1e3:.3f}' if lat else 'none'),
                ('nonfinite_resets', str(loop.nonfinite_before + r.nonfinite_resets)),
                ('tick_errors', str(loop.tick_errors)),
                ('clock_restarts', str(loop.clock_restarts)),
                ('resets', str(n.resets)),
                ('max_force_n', f'{n.cfg.max_force_n:g}'),
                ('max_torque_nm', f'{n.cfg.max_torque_nm:g}'),
                ('peak_tip_deflection_m', f'{r.peak_tip:.6e}'),
                *self._structural_values(),
                ('basis', n.basis.identity), ('basis_file', str(n.cfg.basis_file)),
                ('modes', str(n.stepper.n_modes)),
                ('clock', 'sim' if loop.sim_time else 'wall'),
                ('tick', 'clock' if loop.sim_time else 'publish'),
                ('publish_on_command', str(loop.publish_on_command).lower()),
                ('native_publish', 'on' if native else 'off'),
                ('command_intake', 'native' if native and loop.intake else 'executor'),
                *(loop.status_values() if native else
                  (('native_publishes', '0'), ('native_publish_errors', '0')))]

    def _structural_values(self) -> list[tuple[str, str]]:
        """Bending stress per load station (last and peak, Pa) and refused parameters."""
        n = self.node
        s = n.structural
        out = [('load_stations', ','.join(s.load_names)),
               ('sensor_stations', ','.join(s.sensor_names) or 'none')]
        if s.has_stress:
            for name in s.load_names:
                out.append((f'stress_pa.{name}', f'{s.last_stress.get(name, 0.0):.6e}'))
                out.append((f'peak_stress_pa.{name}', f'{s.peak_stress[name]:.6e}'))
            out.append(('max_stress_pa', f'{max(s.peak_stress.values(), default=0.0):.6e}'))
        else:
            out.append(('max_stress_pa', 'n/a (no section geometry in the basis)'))
        out.append(('parameter_refusals', str(n.parameter_refusals)))
        if n.parameter_refusal:
            out.append(('last_parameter_refusal', n.parameter_refusal))
        return out
