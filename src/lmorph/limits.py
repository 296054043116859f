"""The limits of lmorph: what is refused before it starts, and how to raise what can be raised.

Every job whose size follows from its inputs (a derivation, a growth, a random network, the
statistics of a network, a simulation and its recording, a control run, a study, an evolution)
is costed from those inputs before anything large is allocated, and refused with a
:class:`~lmorph.errors.LimitError` (or the :class:`~lmorph.errors.GrammarError` of a grammar)
that names the key or option and the limit. docs/limits.md lists them with the reasons.

Memory: one limit for every prediction in bytes, :func:`max_memory`, by default
:data:`DEFAULT_MAX_MEMORY`; ``lmorph --max-memory SIZE COMMAND ...`` or the environment variable
``LMORPH_MAX_MEMORY`` (``512M``, ``8G``, ``8GiB``, a number of bytes) raises or lowers it; study and
evolution workers inherit it. The other limits are counts, constants of this module.
"""

from __future__ import annotations

import math
import os
import re

from lmorph.errors import LimitError

#: memory one job may plan to hold (a derivation's words, a recording, a control run), bytes
DEFAULT_MAX_MEMORY = 4 * 2**30
MEMORY_ENV = "LMORPH_MAX_MEMORY"

#: derivation steps (``lsystem.iterations``, ``lmorph derive -n``)
MAX_ITERATIONS = 100_000
#: symbols the general derivation engine (parameters, contexts, guards, ``%``) may produce in
#: one derivation, all steps together: about 2 µs each, so some 4 s
MAX_GENERAL_SYMBOLS = 2_000_000
#: masses and springs of one network (a file, a growth, a random network)
MAX_MASSES = 100_000
MAX_SPRINGS = 1_000_000
#: masses a growth may look at, summed over the word's instructions (each looks at every mass
#: at least once): bounds the time of a growth, some 10 s
MAX_GROWTH_WORK = 5_000_000_000
#: masses of a random network (placement grows with the square)
MAX_RANDOM_MASSES = 20_000
#: steps of a Delaunay network's spring removal (removals × edges) or of its search for extra
#: springs (pairs of masses), in Python: some 10 s
MAX_RANDOM_WORK = 20_000_000
#: spring pairs ``lmorph show`` tests for crossings (more: the count is skipped, not refused)
MAX_CROSSING_TESTS = 50_000_000
#: steps of one simulation (``--steps``, or a control run's training or exploitation run)
MAX_STEPS = 20_000_000
#: the shortest step, s (``physics.dt``, ``lmorph simulate --dt``): a shorter one moves nothing
#: in any number of steps lmorph allows (1e-9 s x MAX_STEPS = 0.02 s), and its time
#: stamps stop being distinct once the clock passes some 1e7 s
MIN_DT = 1e-9
#: local worker processes of a study or an evolution, per core this process may use: more
#: than the cores only share them (a warning), more than this many per core are not started
#: (``--workers`` is lowered to it, with the warning)
MAX_WORKERS_PER_CORE = 4
#: integration substeps per step (the experiment file's ``physics.substeps`` has the same bound)
MAX_SUBSTEPS = 1000
#: integration substeps of one simulation, all steps together
MAX_TOTAL_SUBSTEPS = 2_000_000_000
#: size of an input file read whole (TOML, CSV trajectory), bytes
MAX_TEXT_FILE_BYTES = 64 * 2**20
#: size of a network JSON file, bytes
MAX_NETWORK_FILE_BYTES = 512 * 2**20
#: rows of a CSV trajectory
MAX_CSV_ROWS = 1_000_000
#: evaluations of one study (variants × networks × families)
MAX_STUDY_TASKS = 10_000_000
#: network evaluations of one evolution (generations × population × networks)
MAX_EVOLVE_EVALUATIONS = 10_000_000

_UNITS = {
    "": 1,
    "b": 1,
    "k": 10**3,
    "kb": 10**3,
    "kib": 2**10,
    "m": 10**6,
    "mb": 10**6,
    "mib": 2**20,
    "g": 10**9,
    "gb": 10**9,
    "gib": 2**30,
    "t": 10**12,
    "tb": 10**12,
    "tib": 2**40,
}


def parse_size(text: str) -> int:
    """Bytes of a size such as ``512M``, ``8G``, ``8GiB``, ``1e9`` (K, M, G, T are powers of
    1000; KiB, MiB, GiB, TiB of 1024).

    Raises:
        LimitError: not a size, or not > 0.
    """
    m = re.fullmatch(r"\s*([0-9.eE+]+)\s*([A-Za-z]*)\s*", str(text))
    unit = m.group(2).lower() if m else None
    try:
        value = float(m.group(1)) if m else math.nan
    except ValueError:
        value = math.nan
    if unit not in _UNITS or not math.isfinite(value) or value <= 0:
        raise LimitError(f"{text!r} is not a memory size (examples: 512M, 8G, 8GiB, 1e9)")
    return int(value * _UNITS[unit])


def max_memory() -> int:
    """The memory limit in bytes: ``LMORPH_MAX_MEMORY`` if set, else :data:`DEFAULT_MAX_MEMORY`.

    Raises:
        LimitError: the variable is set to something that is not a size.
    """
    text = os.environ.get(MEMORY_ENV)
    if not text:
        return DEFAULT_MAX_MEMORY
    try:
        return parse_size(text)
    except LimitError as exc:
        raise LimitError(f"{MEMORY_ENV}: {exc}") from None


def set_max_memory(size: str | int) -> int:
    """Set the memory limit for this process and the workers it starts; returns the bytes."""
    value = parse_size(str(size)) if not isinstance(size, int) else size
    if value <= 0:
        raise LimitError(f"the memory limit must be > 0, got {value}")
    os.environ[MEMORY_ENV] = str(value)
    return value


def format_bytes(n: float) -> str:
    """``1.5 GiB``, ``320 MiB``, ``12 KiB``, ``900 B``."""
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{int(n)} B"


def memory_hint() -> str:
    return f"the memory limit of {format_bytes(max_memory())} (lmorph --max-memory, {MEMORY_ENV})"


def check_memory(nbytes: float, what: str) -> None:
    """Refuse a job that would need more than :func:`max_memory` bytes.

    ``what`` names the job and the input that decides its size, e.g.
    ``"--steps 1000000000: the recording (1,000,000,001 rows of 40 springs)"``.

    Raises:
        LimitError: ``what: would need X of memory, more than the memory limit of Y (...)``.
    """
    if not math.isfinite(nbytes) or nbytes > max_memory():
        need = "more than any machine has" if not math.isfinite(nbytes) else format_bytes(nbytes)
        raise LimitError(f"{what} would need {need} of memory, more than {memory_hint()}")


def check_count(value: float, limit: int, what: str, name: str) -> None:
    """Refuse a count above a limit of this module: ``what: N, more than NAME = LIMIT``.

    Raises:
        LimitError: naming ``what`` and ``lmorph.limits.NAME``.
    """
    if not math.isfinite(value) or value > limit:
        shown = f"{value:,.0f}" if math.isfinite(value) else str(value)
        raise LimitError(f"{what}: {shown}, more than lmorph.limits.{name} = {limit:,}")
