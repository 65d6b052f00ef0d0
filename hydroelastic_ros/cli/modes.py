"""
``hydroelastic_modes``: dry and wet modal basis of a body description.

    hydroelastic_modes BODY.yaml -o BASIS.npz [--json REPORT.json] [--plots DIR]
                       [--wetted-fraction F] [--free-surface none|phi_zero]
                       [--beam euler|timoshenko] [--panels N] [--elements N] [--quiet]

Bad input prints one line naming the problem and exits with status 2; an existing output is
never replaced by a partial one.
"""
from __future__ import annotations

import os

# Small dense problems: one BLAS thread is faster than contending for two cores (measured).
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

import argparse  # noqa: E402, I100
from pathlib import Path  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

from . import run_program  # noqa: E402


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are one line and status 2, as every input error."""

    def error(self, message: str) -> None:  # noqa: D102 - argparse hook
        from . import one_line
        self.exit(2, one_line(f'{self.prog}: {message} (see --help)') + '\n')


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog='hydroelastic_modes', description=__doc__.split('\n')[0])
    p.add_argument('body', help='body description (YAML)')
    p.add_argument('-o', '--output', help='basis file to write (.npz); required with a structure')
    p.add_argument('--json', dest='json_path', help='write the JSON report here')
    p.add_argument('--plots', help='write mode-shape and C_a(x) plots into this directory')
    p.add_argument('--wetted-fraction', type=float, help='override immersion.wetted_fraction')
    p.add_argument('--free-surface', choices=('none', 'phi_zero'),
                   help='override immersion.free_surface')
    p.add_argument('--beam', choices=('euler', 'timoshenko'), help='override structure.model')
    p.add_argument('--panels', type=int, help='override mesh.panels')
    p.add_argument('--elements', type=int, help='override mesh.elements')
    p.add_argument('--force', action='store_true', help='overwrite an existing output')
    p.add_argument('-q', '--quiet', action='store_true', help='no progress, no tables')
    return p


class _Progress:
    """Progress lines on stderr with the elapsed time (silent with --quiet)."""

    def __init__(self, quiet: bool):
        self.t0 = time.perf_counter()
        self.quiet = quiet

    def __call__(self, msg: str) -> None:
        if not self.quiet:
            print(f'[{time.perf_counter() - self.t0:6.2f} s] {msg}', file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> dict:
    """Compute, write and return the report (raises HydroelasticError on bad input)."""
    import dataclasses

    from ..core.wet_modes import solve_modes
    from ..io.basis import basis_from_result, save_basis
    from ..io.body import load_body
    from ..io.build import check_solvable
    from ..io.errors import BodyError
    from ..io.report import build_report, table1, table2, write_report

    say = _Progress(args.quiet)
    body = load_body(args.body)
    if args.wetted_fraction is not None or args.free_surface is not None:
        body = body.with_immersion(wetted_fraction=args.wetted_fraction,
                                   free_surface=args.free_surface)
    if args.beam is not None:
        body = body.with_beam_model(args.beam)
    if args.panels is not None:
        if not 16 <= args.panels <= 8000:
            raise BodyError(f'--panels: expected 16..8000, got {args.panels}')
        body = dataclasses.replace(body, panels=args.panels)
    if args.elements is not None:
        if not 4 <= args.elements <= 2000:
            raise BodyError(f'--elements: expected 4..2000, got {args.elements}')
        body = dataclasses.replace(body, elements=args.elements)
    outputs = [x for x in (args.output, args.json_path) if x]
    for out in outputs:
        if Path(out).exists() and not args.force:
            raise BodyError(f'{out}: exists; pass --force to overwrite')
    problem, beam = check_solvable(body)
    say(f'body {body.name!r}: L = {body.meridian.length:g} m, wetted fraction '
        f'{body.wetted_fraction:g}, free surface {body.free_surface}')
    if beam is None:
        from ..core.added_mass import rigid_added_mass
        x0 = problem.wetted_centroid_x
        say(f'fluid only: {body.panels} panels')
        rigid = rigid_added_mass(problem, n_panels=body.panels, origin_x=x0)
        report = build_report(body, problem, rigid=rigid, origin='centre_of_volume',
                              origin_x=x0)
        if args.output:
            say('no structure block: no basis file written (added mass only)')
    else:
        result = solve_modes(beam, problem, n_panels=body.panels, progress=say)
        report = build_report(body, problem, rigid=result.added.rigid, origin='structural_cg',
                              origin_x=result.x_origin, result=result)
        if args.output:
            save_basis(args.output, basis_from_result(result, body=body))
            say(f'wrote {args.output}')
        if args.plots:
            from .plots import plot_modes
            for f in plot_modes(result, problem, args.plots):
                say(f'wrote {f}')
    if args.json_path:
        write_report(args.json_path, report)
        say(f'wrote {args.json_path}')
    if not args.quiet:
        print(f'# {body.name}: wetted fraction {body.wetted_fraction:g}, '
              f'free surface {body.free_surface}')
        if report['modes']:
            print('Table 1 form (frequencies, order numbers, wet/dry ratio)')
            print(table1(report))
            print('Table 2 form (generalized masses, added-mass coefficients)')
        print(table2(report) if report['modes'] else
              f"C_a axial {report['added_mass']['Ca_axial']:.4f}, transverse "
              f"{report['added_mass']['Ca_transverse']:.4f}, pitch "
              f"{report['added_mass']['Ca_pitch']:.4f}")
    return report


def main(argv: list[str] | None = None) -> int:
    """Run ``hydroelastic_modes`` with ``argv``; return the exit status."""
    return run_program('hydroelastic_modes', run, _parser().parse_args(argv))


if __name__ == '__main__':
    sys.exit(main())
