"""
The run metadata record of a recording: what a replay needs to reproduce a live run.

A node recording (and a replay's output) carries one MCAP Metadata record named
:data:`METADATA_NAME` with string values: ``t0_ns`` (the time origin, ns), ``source``,
``basis_file``, ``basis_sha256`` and ``parameters`` (the run configuration as a JSON object).
Resets are marked by records named ``METADATA_NAME + '.reset'``. See doc/design.md §5.

Reading is strict: a record that is present but malformed (non-JSON or wrongly typed
parameters, a non-integer or negative t0) is a RecordingError naming the key, never a
traceback.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import json
from typing import Any, Mapping, Optional

from hydroelastic_ros.io.errors import RecordingError

__all__ = ['METADATA_NAME', 'PUBLISH_ON_COMMAND_KEY', 'RESET_METADATA_NAME', 'RunMetadata',
           'parse_run_metadata', 'run_metadata']

METADATA_NAME = 'hydroelastic_ros'
RESET_METADATA_NAME = METADATA_NAME + '.reset'
_T_MAX = 2 ** 63 - 1
_MAX_PARAMETERS_CHARS = 1 << 20


@dataclass(frozen=True)
class RunMetadata:
    """The checked content of a run metadata record (every field optional)."""

    t0_ns: Optional[int] = None
    basis_file: Optional[str] = None
    basis_sha256: Optional[str] = None
    source: Optional[str] = None
    parameters: dict = field(default_factory=dict)
    publish_on_command: bool = False      # outputs also at each command's effect step


PUBLISH_ON_COMMAND_KEY = 'publish_on_command'


def run_metadata(*, t0_ns: int, source: str, basis_file: str, basis_sha256: str,
                 parameters: Mapping[str, Any], publish_on_command: bool = False,
                 **extra: str) -> dict[str, str]:
    """
    Return the string map of a run metadata record (for ``McapWriter.add_metadata``).

    ``extra`` adds informative string entries (the node adds ``node`` and ``clock``).
    """
    out = {'t0_ns': str(int(t0_ns)), 'source': str(source), 'basis_file': str(basis_file),
           'basis_sha256': str(basis_sha256),
           'parameters': json.dumps(dict(parameters), sort_keys=False),
           PUBLISH_ON_COMMAND_KEY: 'true' if publish_on_command else 'false'}
    out.update({k: str(v) for k, v in extra.items()})
    return out


def parse_run_metadata(meta: Optional[Mapping[str, str]], where: str) -> RunMetadata:
    """
    Check a run metadata record read from ``where``; RecordingError on a malformed value.

    ``meta`` is the record's string map, or None when the recording has none (then every
    field is unset).
    """
    if not meta:
        return RunMetadata()
    t0 = meta.get('t0_ns')
    if t0 is not None:
        try:
            t0 = int(t0, 10)
        except (TypeError, ValueError):
            raise RecordingError(f'{where}: {METADATA_NAME} metadata t0_ns: expected an integer '
                                 f'number of ns, got {str(t0)[:40]!r}') from None
        if not 0 <= t0 <= _T_MAX:
            raise RecordingError(f'{where}: {METADATA_NAME} metadata t0_ns: {t0} is outside '
                                 f'[0, 2^63) ns')
    params: Any = {}
    text = meta.get('parameters')
    if text is not None:
        if len(text) > _MAX_PARAMETERS_CHARS:
            raise RecordingError(f'{where}: {METADATA_NAME} metadata parameters: '
                                 f'{len(text)} characters, more than {_MAX_PARAMETERS_CHARS}')
        try:
            params = json.loads(text)
        except (ValueError, RecursionError) as err:
            raise RecordingError(f'{where}: {METADATA_NAME} metadata parameters: not JSON '
                                 f'({type(err).__name__})') from None
        if not isinstance(params, dict):
            raise RecordingError(f'{where}: {METADATA_NAME} metadata parameters: expected a '
                                 f'JSON object, got {type(params).__name__}')
    sha = meta.get('basis_sha256') or None
    if sha is not None and (len(sha) != 64 or any(c not in '0123456789abcdef' for c in sha)):
        raise RecordingError(f'{where}: {METADATA_NAME} metadata basis_sha256: expected 64 hex '
                             f'digits, got {sha[:20]!r}')
    poc = meta.get(PUBLISH_ON_COMMAND_KEY, 'false')
    if poc not in ('true', 'false'):
        raise RecordingError(f'{where}: {METADATA_NAME} metadata {PUBLISH_ON_COMMAND_KEY}: '
                             f'expected true or false, got {str(poc)[:20]!r}')
    return RunMetadata(t0_ns=t0, basis_file=meta.get('basis_file') or None, basis_sha256=sha,
                       source=meta.get('source'), parameters=params,
                       publish_on_command=poc == 'true')
