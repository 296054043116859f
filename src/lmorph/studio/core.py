"""The studio's one adapter into lmorph: every call the studio makes into the core is here.

The server and its worker processes call only the functions of this module; they in turn call
the same public API as the command line (``lmorph.config``, ``lmorph.lsystem``,
``lmorph.growth``, ``lmorph.baselines``, ``lmorph.experiment``), so a studio result is the CLI's
result. When a core signature changes, this is the one file to adapt.

Every function takes plain data (the editor's TOML text, a source name, a seed) and returns a
JSON-ready dict; user errors raise :class:`lmorph.errors.LmorphError` with the CLI's message,
which :func:`error_list` maps to lines of the text.

A live run keeps the masses' positions (``run_experiment(..., record_positions=True)``); a run
directory does not store them (``recording.npz`` would triple), so :func:`replay_positions`
re-runs its control phase with ``run_control(..., record_positions=True)``, which is
deterministic, and checks that its end-effector path equals the recorded one bit for bit.
"""

from __future__ import annotations

import json
import math
import tempfile
import tomllib
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from lmorph.errors import ConfigError, LmorphError
from lmorph.studio.tomlmap import key_lines, locate

Progress = Callable[[dict[str, Any]], None]

#: Longest word text sent to the page per iteration (the counts are always exact).
WORD_CHARS = 6000
#: Most growth events sent for animation; longer growths show the finished network only.
MAX_EVENTS = 20_000
#: Frames of a run animation: at most this many, at most FPS per simulated second.
MAX_FRAMES = 2400
FPS = 30
#: Points of the error-over-time series.
ERROR_POINTS = 3000

EXPERIMENT_KEYS = frozenset(
    {"seed", "physics", "trajectory", "learning", "exploitation", "perturbation"}
)


# ------------------------------------------------------------------------------ documents
#: What a TOML file is, by its tables: the view that opens it.
FILE_KINDS = ("experiment", "growth", "grammar", "study", "evolution", "random")


def table_kind(table: dict[str, Any]) -> str:
    """:data:`FILE_KINDS`: a study file (``[study]``, ``lmorph study``), an evolution file
    (``[evolve]``, ``lmorph evolve``), a random-network file (``[random]``, ``lmorph random``),
    else :func:`kind_of` (experiment, growth file, grammar)."""
    if "study" in table:
        return "study"
    if "evolve" in table:
        return "evolution"
    if "random" in table and not EXPERIMENT_KEYS & set(table) and "lsystem" not in table:
        return "random"
    return kind_of(table)


def file_kind(path: Path) -> str | None:
    """The :func:`table_kind` of a TOML file on disk, None if it is not readable TOML (or not
    a ``.toml`` file, or larger than 1 MiB)."""
    try:
        if path.suffix != ".toml" or path.stat().st_size > 2**20:
            return None
        return table_kind(tomllib.loads(path.read_text(encoding="utf-8")))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return None


def parse_text(text: str, source: str) -> dict[str, Any]:
    """The editor's text as a TOML table; bad TOML raises ConfigError like ``load_toml``."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: invalid TOML: {exc}") from None


def kind_of(table: dict[str, Any]) -> str:
    """``experiment``, ``growth`` (``lmorph grow`` file) or ``grammar`` (``lmorph derive``).

    The rule of ``lmorph grow``: a file with experiment-only keys is an experiment; otherwise a
    file with ``[growth]`` is a growth file, one with only ``[lsystem]`` a grammar. A file with
    neither is read as an experiment (over the default, like ``lmorph run``).
    """
    if EXPERIMENT_KEYS & set(table):
        return "experiment"
    if "growth" in table:
        return "growth"
    if "lsystem" in table:
        return "grammar"
    return "experiment"


def error_list(message: str, text: str | None, source: str | None) -> list[dict[str, Any]]:
    """One entry per line of an lmorph error message: ``{message, key, line}``."""
    lines = key_lines(text) if text else {}
    out = []
    for msg in str(message).splitlines() or [str(message)]:
        key, line = locate(msg, source or "", lines) if source is not None else (None, None)
        out.append({"message": msg, "key": key, "line": line})
    return out


def _check_seed(seed: Any) -> int | None:
    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"--seed must be an integer >= 0, got {seed!r}")
    return seed


def growth_tables(table: dict[str, Any], source: str, seed: int | None) -> tuple[Any, int | None]:
    """The growth tables and seed of a document, as ``lmorph grow FILE --seed S`` reads them.

    The same rule as ``lmorph.commands.grow.load_tables`` (which takes a path): an experiment's
    ``[lsystem]``, ``[arm]`` and ``[growth]`` are read over the embedded default and its ``seed``
    is the default seed; a growth file is read as it is.
    """
    from lmorph.config import default_table, merge
    from lmorph.growth import parse_growth_tables

    seed = _check_seed(seed)
    if kind_of(table) != "experiment":
        return parse_growth_tables(table, source), seed
    grown = {k: v for k, v in table.items() if k in ("lsystem", "arm", "growth")}
    raw = merge(default_table(), grown)
    if seed is None:
        seed = table.get("seed", raw["seed"])
        if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
            raise ConfigError(f"{source}: seed: must be an integer >= 0, got {seed!r}")
    return parse_growth_tables(raw, source), seed


def grammar_of(table: dict[str, Any], source: str, seed: int | None) -> tuple[Any, Any, int]:
    """``(grammar, growth tables or None, derivation seed)`` of a document."""
    from lmorph.lsystem import Grammar

    seed = _check_seed(seed)
    if kind_of(table) == "grammar":
        lsys = table["lsystem"]
        if not isinstance(lsys, dict):
            raise ConfigError(f"{source}: lsystem must be a table, not {type(lsys).__name__}")
        grammar = Grammar.from_table(lsys, source=source, key_prefix="lsystem")
        return grammar, None, grammar.seed if seed is None else seed
    gf, gseed = growth_tables(table, source, seed)
    return gf.grammar, gf, gf.grammar.seed if gseed is None else gseed


# ------------------------------------------------------------------------------ validation
_SLIDERS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("seed", {"min": 0, "max": 100, "step": 1, "int": True}),
    ("lsystem.iterations", {"min": 0, "max": 12, "step": 1, "int": True}),
    ("lsystem.seed", {"min": 0, "max": 100, "step": 1, "int": True}),
    ("growth.seed", {"min": 0, "max": 100, "step": 1, "int": True}),
    ("growth.heading_deg", {"min": -180, "max": 180, "step": 1}),
    ("growth.constraints.spring_length[0]", {"min": 0.05, "max": 10, "step": 0.05}),
    ("growth.constraints.spring_length[1]", {"min": 0.5, "max": 50, "step": 0.5}),
    ("growth.constraints.min_mass_distance", {"min": 0, "max": 5, "step": 0.05}),
    ("growth.constraints.min_angle_deg", {"min": 0, "max": 90, "step": 1}),
    ("growth.constraints.region.radius", {"min": 1, "max": 50, "step": 0.5}),
    ("trajectory.radius", {"min": 0.5, "max": 10, "step": 0.1}),
    ("trajectory.period", {"min": 1, "max": 20, "step": 0.5}),
    ("learning.cycles", {"min": 0.5, "max": 10, "step": 0.5}),
    ("learning.noise", {"min": 0, "max": 0.1, "step": 0.001}),
    ("learning.ridge", {"min": 0, "max": 0.01, "step": 0.0001}),
    ("exploitation.free_cycles", {"min": 0.5, "max": 10, "step": 0.5}),
    ("exploitation.fade_cycles", {"min": 0.1, "max": 3, "step": 0.1}),
)
_SYMBOL_SLIDERS: dict[str, dict[str, Any]] = {
    "r1": {"min": 0, "max": 20, "step": 0.1},
    "r2": {"min": 0.1, "max": 20, "step": 0.1},
    "spread_deg": {"min": 0, "max": 360, "step": 1},
    "m": {"min": 0.1, "max": 10, "step": 0.1},
    "distance": {"min": 0, "max": 10, "step": 0.1},
    "angle_deg": {"min": -180, "max": 180, "step": 1},
    "jitter_deg": {"min": 0, "max": 90, "step": 1},
}
_RANGE_MAX = {"k1": 100.0, "k3": 1000.0, "d1": 100.0, "d3": 1000.0}


def _get(table: Any, key: str) -> Any:
    node = table
    for part in key.replace("[", ".[").split("."):
        if part.startswith("["):
            idx = int(part[1:-1])
            if not isinstance(node, list) or idx >= len(node):
                return None
            node = node[idx]
        else:
            if not isinstance(node, dict) or part not in node:
                return None
            node = node[part]
    return node


def sliders(table: dict[str, Any], lines: dict[str, int]) -> list[dict[str, Any]]:
    """Slider specs for the numbers written in the text: iterations, seeds, ring radii, spring
    ranges, constraints, a few control settings. Only keys present in the text get one."""
    specs: list[tuple[str, dict[str, Any]]] = list(_SLIDERS)
    growth = table.get("growth")
    if isinstance(growth, dict):
        symbols = growth.get("symbols")
        if isinstance(symbols, dict):
            for sym, ins in symbols.items():
                if not isinstance(ins, dict):
                    continue
                for name, spec in _SYMBOL_SLIDERS.items():
                    specs.append((f"growth.symbols.{sym}.{name}", spec))
        for name, top in _RANGE_MAX.items():
            for end in (0, 1):
                spec = {"min": 0.1, "max": top, "step": 0.1}
                specs.append((f"growth.springs.{name}[{end}]", spec))
    out = []
    for key, spec in specs:
        if key not in lines:
            continue
        value = _get(table, key)
        if isinstance(value, bool) or not isinstance(value, int | float):
            continue
        if not math.isfinite(value):
            continue
        s = dict(spec)
        s["min"] = min(s["min"], value)
        s["max"] = max(s["max"], value * 2 if value > 0 else s["max"])
        out.append({"key": key, "value": value, "line": lines[key], **s})
    return out


def validate(text: str, source: str, base: str | None = None) -> dict[str, Any]:
    """Validate the editor's text as the CLI would read the file; never raises a user error.

    The kind (:func:`table_kind`) says which command reads it: a study file is checked as
    ``lmorph study`` does, an evolution file as ``lmorph evolve``, a ``[random]`` table as a
    random family's; ``base`` is the folder its relative paths start from.
    Returns ``{"kind", "ok", "errors": [{message, key, line}], "sliders": [...],
    "symbols": {symbol: op}}``, and for a study or evolution file its form's ``fields``
    (:func:`form_fields`, also when it does not validate) and its resolved ``settings``.
    """
    from lmorph.config import build_experiment
    from lmorph.evolve.config import build_evolution
    from lmorph.growth import parse_growth_tables
    from lmorph.io.validation import parse_section
    from lmorph.lsystem import Grammar
    from lmorph.lsystem.turtle import turtle_section
    from lmorph.study.config import build_study
    from lmorph.study.evaluate import RandomSection

    out: dict[str, Any] = {"kind": None, "ok": False, "errors": [], "sliders": [], "symbols": {}}
    try:
        table = parse_text(text, source)
    except LmorphError as exc:
        out["errors"] = error_list(str(exc), text, source)
        return out
    kind = table_kind(table)
    out["kind"] = kind
    lines = key_lines(text)
    out["sliders"] = sliders(table, lines)
    base_dir = None if base is None else Path(base)
    try:
        if kind in ("study", "evolution"):
            out["fields"] = form_fields(table, lines)
        if kind == "study":
            study = build_study(table, source, base_dir)
            out["settings"] = {
                **study.settings.model_dump(mode="json"),
                "variants": [getattr(v, "name", str(v)) for v in study.variants],
            }
        elif kind == "evolution":
            out["settings"] = build_evolution(table, source, base_dir).settings.model_dump(
                mode="json"
            )
        elif kind == "random":
            parse_section(RandomSection, table["random"], source, "random")
        elif kind == "experiment":
            exp = build_experiment(table, source)
            out["symbols"] = _symbol_ops(exp.growth_file.growth)
        elif kind == "growth":
            gf = parse_growth_tables(table, source)
            out["symbols"] = _symbol_ops(gf.growth)
        else:
            lsys = table["lsystem"]
            if not isinstance(lsys, dict):
                raise ConfigError(f"{source}: lsystem must be a table, not {type(lsys).__name__}")
            Grammar.from_table(lsys, source=source, key_prefix="lsystem")
            turtle_section(table, source)
    except LmorphError as exc:
        out["errors"] = error_list(str(exc), text, source)
        return out
    out["ok"] = True
    return out


def _symbol_ops(growth: Any) -> dict[str, str]:
    return {sym: ins.op for sym, ins in growth.symbols.items()}


def _plain_value(value: object, lists: bool = False) -> bool:
    """A finite number, a string or a boolean (or, with ``lists``, a list of them)."""
    if lists and isinstance(value, list):
        return all(_plain_value(x) for x in value)
    if isinstance(value, float):
        return math.isfinite(value)
    return isinstance(value, bool | int | str)


def form_fields(table: dict[str, Any], lines: dict[str, int]) -> list[dict[str, Any]]:
    """The form of a study or evolution file: every value written in the text that is a
    number, string, boolean or list of them, as ``{key, value, line}`` in the text's order
    (key paths as :func:`set_value` takes them; tables of tables flattened with dots)."""
    out: list[dict[str, Any]] = []

    def walk(node: Any, prefix: str) -> None:
        if isinstance(node, dict):
            for k, v in node.items():
                walk(v, f"{prefix}.{k}" if prefix else str(k))
        elif isinstance(node, list) and node and all(isinstance(x, dict) for x in node):
            for i, v in enumerate(node):
                walk(v, f"{prefix}[{i}]")
        elif prefix in lines and _plain_value(node, lists=True):
            out.append({"key": prefix, "value": node, "line": lines[prefix]})

    walk(table, "")
    return sorted(out, key=lambda f: f["line"])


def set_value(text: str, key: str, value: object) -> str:
    """The text with one value changed in place (comments and layout kept), for the sliders and
    the study and evolution forms.

    ``key`` is a key path of the text (``growth.symbols.a.r1``, ``growth.springs.k1[0]``,
    ``perturbation[0].start``, ``study.families``); only keys already written can be set;
    ``value`` a finite number, a string, a boolean or a list of them.
    """
    import tomlkit

    if not _plain_value(value, lists=True):
        raise ConfigError(
            f"{key}: a value must be a finite number, a string, true/false or a list of them, "
            f"got {value!r}"
        )
    doc = tomlkit.parse(text)
    parts = [p for p in key.replace("[", ".[").split(".") if p]
    node: Any = doc
    for part in parts[:-1]:
        node = node[int(part[1:-1])] if part.startswith("[") else node.get(part)
        if node is None:
            raise ConfigError(f"{key}: not in the text")
    last = parts[-1]
    try:
        if last.startswith("["):
            node[int(last[1:-1])] = value
        else:
            if last not in node:
                raise ConfigError(f"{key}: not in the text")
            node[last] = value
    except (IndexError, KeyError, TypeError):
        raise ConfigError(f"{key}: not in the text") from None
    return tomlkit.dumps(doc)


# ------------------------------------------------------------------------------ derive
def derive_view(
    text: str, source: str, seed: int | None = None, progress: Progress | None = None
) -> dict[str, Any]:
    """Every word of the derivation with its symbol counts, the predicted lengths and size."""
    from lmorph.lsystem import derive, predicted_lengths, word_to_text
    from lmorph.lsystem.turtle import MAX_SEGMENTS, interpret, turtle_section

    table = parse_text(text, source)
    grammar, gf, dseed = grammar_of(table, source, seed)
    words = derive(grammar, seed=dseed)
    turtle = None
    if gf is None:  # a plain grammar: each word drawn by the turtle (ABOP, L-Py)
        settings = turtle_section(table, source)
        budget = MAX_SEGMENTS
        drawings = []
        for w in words:
            d = interpret(w, settings, limit=max(budget, 0))
            budget -= len(d["segments"]) + len(d["moves"])
            d["segments"] = [[round(v, 5) for v in seg] for seg in d["segments"]]
            d["moves"] = [[round(v, 5) for v in seg] for seg in d["moves"]]
            drawings.append(d)
        turtle = {
            "angle_deg": settings.angle_deg,
            "step": settings.step,
            "heading_deg": settings.heading_deg,
            "given": "turtle" in table,
            "steps": drawings,
        }
    predicted = predicted_lengths(grammar)
    ops = _symbol_ops(gf.growth) if gf is not None else {}
    steps: list[dict[str, Any]] = []
    for i, w in enumerate(words):
        counts = Counter(m.name for m in w)
        shown = w
        if len(w) > WORD_CHARS // 2:
            shown = w[: WORD_CHARS // 2]
        textw = word_to_text(shown, grammar.modules)
        truncated = len(shown) < len(w) or len(textw) > WORD_CHARS
        steps.append(
            {
                "iteration": i,
                "length": len(w),
                "text": textw[:WORD_CHARS],
                "truncated": truncated,
                "counts": dict(sorted(counts.items())),
            }
        )
    final = steps[-1]["counts"]
    size = None
    if gf is not None:
        fixed = len(gf.arm.inputs) + len(gf.arm.anchors)
        masses = springs = 0
        for sym, n in final.items():
            ins = gf.growth.symbols.get(sym)
            if ins is None:
                continue
            if ins.op == "mass":
                masses += n
                springs += n if getattr(ins, "link", True) else 0
            elif ins.op == "spring":
                springs += n
        size = {"fixed": fixed, "masses_at_most": fixed + masses, "springs_at_most": springs}
    return {
        "seed": dseed,
        "iterations": len(words) - 1,
        "steps": steps,
        "predicted_lengths": predicted,
        "symbols": ops,
        "network_size": size,
        "modules": list(grammar.modules),
        "rewritten": sorted({r.predecessor.name for r in grammar.rules}),
        "turtle": turtle,
    }


# ------------------------------------------------------------------------------ grow
def network_file_text(network: Any) -> str:
    """The network as the exact text ``lmorph grow -o network.json`` writes (``Network.save``)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "network.json"
        network.save(path)
        return path.read_text(encoding="utf-8")


def _net_payload(network: Any) -> dict[str, Any]:
    from lmorph.network_stats import format_stats, network_stats

    stats = network_stats(network)
    return {
        "network": network.to_json(),
        "stats": stats,
        "stats_text": format_stats(stats),
        "file": network_file_text(network),
    }


def _region_json(gf: Any) -> dict[str, Any]:
    region = gf.growth.constraints.region_for(gf.arm)
    return json.loads(region.model_dump_json())


def grow_view(
    text: str,
    source: str,
    seed: int | None = None,
    baselines: bool = False,
    baseline_seed: int | None = None,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """The growth instruction by instruction (``grow_traced``), the finished network with its
    statistics and JSON file text, and optionally the size-matched random baselines."""
    from lmorph.growth import grow_traced
    from lmorph.lsystem import derive

    table = parse_text(text, source)
    gf, gseed = growth_tables(table, source, seed) if kind_of(table) != "grammar" else (None, None)
    if gf is None:
        raise ConfigError(f"{source}: missing table [growth] (a grammar file: derive only)")
    words = derive(gf.grammar, seed=gseed)
    trace = grow_traced(words[-1], gf.arm, gf.growth, gseed, source=source)
    data = trace.to_json()
    events = data.pop("events")
    label = (
        f"seed {gseed}"
        if gseed is not None
        else f"lsystem.seed {gf.grammar.seed}, growth.seed {gf.growth.seed}"
    )
    out: dict[str, Any] = {
        "seed": gseed,
        "seed_label": label,
        "events": events if len(events) <= MAX_EVENTS else None,
        "n_events": len(events),
        "trace": {k: v for k, v in data.items() if k != "network"},
        "grown": _net_payload(trace.network),
        "region": _region_json(gf),
        "symbols": _symbol_ops(gf.growth),
        "instructions": {
            sym: {"op": ins.op, "mode": getattr(ins, "mode", None)}
            for sym, ins in gf.growth.symbols.items()
        },
        "baselines": None,
    }
    if baselines:
        out["baselines"] = baselines_view(gf, trace.network, gseed, baseline_seed)
    return out


def baselines_view(gf: Any, network: Any, seed: int | None, baseline_seed: int | None) -> dict:
    """Delaunay and uniform random networks ``--like`` the grown one (``lmorph random``)."""
    from lmorph.baselines import random_network

    bseed = _check_seed(baseline_seed)
    if bseed is None:
        bseed = gf.growth.seed if seed is None else seed
    out: dict[str, Any] = {"seed": bseed}
    for kind in ("delaunay", "uniform"):
        try:
            net = random_network(kind, gf.arm, gf.growth, bseed, like=network)
            out[kind] = _net_payload(net)
        except LmorphError as exc:
            out[kind] = {"error": str(exc)}
    return out


# ------------------------------------------------------------------------------ run
def build(
    text: str, source: str, seed: int | None = None, task: dict[str, Any] | None = None
) -> Any:
    """The validated experiment of a document (``lmorph run FILE --seed S``), with a task's
    overrides (:func:`task_instance`) applied as a study applies them
    (``lmorph.tasks.closed_loop.task_table``)."""
    from lmorph.config import build_experiment
    from lmorph.tasks.closed_loop import task_table

    experiment = build_experiment(parse_text(text, source), source, seed=_check_seed(seed))
    if task is None:
        return experiment
    inst = task_instance(task)
    over = inst.config.overrides()
    if not over:
        return experiment
    base = {k: v for k, v in experiment.raw.items() if k != "seed"}
    return build_experiment(
        task_table(base, over), f"{source} (task {inst.name!r})", seed=experiment.config.seed
    )


# ------------------------------------------------------------------------------ tasks
def single_run_tasks() -> list[Any]:
    """The registered tasks a single run can be: those whose whole config is overrides of
    the experiment (``lmorph.tasks.closed_loop.ControlTask`` and nothing more), so the run is
    ``lmorph run`` of the experiment with them applied (a task with its own readouts, as
    ``multitask``, needs a study)."""
    from lmorph.tasks import tasks
    from lmorph.tasks.closed_loop import ControlTask

    own = set(ControlTask.model_fields)
    return [
        t
        for t in tasks()
        if issubclass(t.config, ControlTask) and set(t.config.model_fields) <= own
    ]


def task_instance(spec: Any) -> Any:
    """The task instance a run asks for: ``{"kind", "name", "config"}`` (a registered
    single-run task, :func:`single_run_tasks`, its instance name and config keys), validated
    by ``lmorph.tasks.make``.

    Raises:
        ConfigError: not such a mapping, an unknown or not single-run task, a bad key.
    """
    from lmorph.tasks import make

    if not isinstance(spec, dict) or not isinstance(spec.get("kind"), str):
        raise ConfigError("task: must be {kind, name, config} or null")
    kind, name, config = spec["kind"], spec.get("name") or spec["kind"], spec.get("config") or {}
    if not isinstance(name, str) or not isinstance(config, dict):
        raise ConfigError("task: name must be a string and config a table")
    kinds = [t.name for t in single_run_tasks()]
    if kind not in kinds:
        raise ConfigError(
            f"task {name!r}: kind {kind!r} is not a single-run task (those are: "
            f"{', '.join(kinds)}; run the others in a study)"
        )
    return make(kind, instance=None if name == kind else name, **config)


def _choice(inst: Any, description: str, source: str | None) -> dict[str, Any]:
    return {
        "name": inst.name,
        "kind": inst.kind,
        "description": description,
        "config": inst.config.overrides(),
        "source": source,
    }


def task_choices(studies: list[tuple[Path, str]]) -> list[dict[str, Any]]:
    """What the Run view's task selector lists: every single-run task of the registry (its
    defaults), then the single-run instances (``[tasks.NAME]``) of the given study files
    (``(path, name shown)``, in ``[study] tasks`` order; a file or entry that does not read is
    left out). Each ``{name, kind, description, config, source}``."""
    from lmorph.tasks import TaskInstance

    registered = single_run_tasks()
    kinds = {t.name: t for t in registered}
    out = [
        _choice(TaskInstance(t.name, t.name, t.config()), t.description, None) for t in registered
    ]
    for path, rel in studies:
        try:
            table = tomllib.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
            continue
        study, named = table.get("study"), table.get("tasks")
        if not isinstance(study, dict) or not isinstance(named, dict):
            continue
        listed = study.get("tasks")
        order: list[Any] = listed if isinstance(listed, list) else list(named)
        for name in order:
            entry = named.get(name) if isinstance(name, str) else None
            if not isinstance(entry, dict) or entry.get("kind") not in kinds:
                continue
            config = {k: v for k, v in entry.items() if k != "kind"}
            try:
                inst = task_instance({"kind": entry["kind"], "name": name, "config": config})
            except LmorphError:
                continue
            out.append(_choice(inst, kinds[entry["kind"]].description, rel))
    return out


def study_task_table(summary: Any) -> dict[str, Any] | None:
    """A suite study's task × group table (``summary.json``'s ``"tasks"``) as report.html
    draws it: per task and group (``variant/family``) the success rate, its Wilson interval,
    k/n and the heat map's colours (``lmorph.study.report.heat_colour``); and the per-task
    comparisons (``"task_comparisons"``) with their effect text. None without tasks."""
    from lmorph.study.report import comparison_cells, heat_colour

    tasks = summary.get("tasks") if isinstance(summary, dict) else None
    if not isinstance(tasks, dict) or not tasks:
        return None
    entries = {n: e for n, e in tasks.items() if isinstance(e, dict)}
    groups = list(dict.fromkeys(g for e in entries.values() for g in e))
    rows = []
    for name, entry in entries.items():
        cells: list[dict[str, Any] | None] = []
        for g in groups:
            e = entry.get(g)
            s = e.get("success") if isinstance(e, dict) else None
            if not isinstance(s, dict):
                cells.append(None)
                continue
            background, colour = heat_colour(s.get("rate"))
            cell = {k: s.get(k) for k in ("rate", "low", "high", "k", "n")}
            cells.append({**cell, "background": background, "colour": colour})
        rows.append({"task": name, "cells": cells})
    comparisons = []
    for c in summary.get("task_comparisons") or []:
        if not isinstance(c, dict) or "variant" not in c:
            continue
        group, effect = comparison_cells(c)
        comparisons.append(
            {
                "task": c.get("task"),
                "metric": c.get("label", c.get("metric")),
                "group": group,
                "against": c.get("grown_vs"),
                "test": c.get("test"),
                "effect": effect,
                "p": c.get("p"),
                "p_holm": c.get("p_holm"),
                "favours": c.get("favours"),
            }
        )
    return {"groups": groups, "rows": rows, "comparisons": comparisons}


def run_view(
    text: str,
    source: str,
    seed: int | None = None,
    out: str | None = None,
    gif: bool = False,
    progress: Progress | None = None,
    out_label: str | None = None,
    task: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Run the experiment (``run_experiment``), reporting each phase, and return the animation.

    ``out`` is the run directory (an absolute path the server has checked) or None to compute
    only; ``out_label`` the name to show for it; ``task`` a single-run task instance
    (:func:`task_instance`) whose overrides are applied, named in the result's ``task``.
    """
    import time

    from lmorph.experiment import run_experiment, summary_lines

    started = time.perf_counter()
    experiment = build(text, source, seed, task)
    inst = None if task is None else task_instance(task)
    named = (
        None
        if inst is None
        else {"name": inst.name, "kind": inst.kind, "config": inst.config.overrides()}
    )

    def on_phase(name: str) -> None:
        if progress is not None:
            progress({"phase": name, "t": time.perf_counter() - started})

    result = run_experiment(
        experiment,
        out,
        animation=bool(gif and out),
        progress=False,
        command_line=["lmorph", "studio"],
        on_phase=on_phase,
        record_positions=True,
        task=named,
    )
    control = result.control
    ex = control.exploitation
    positions = None if ex is None else getattr(ex, "positions", None)
    note = None
    if progress is not None:
        progress({"phase": "done", "t": time.perf_counter() - started})
    rec = {
        "time": np.asarray(control.time),
        "angles": None if ex is None else np.asarray(ex.angles),
        "effector": None if ex is None else np.asarray(ex.effector),
        "target": np.asarray(control.target),
    }
    payload = animation_payload(
        result.network, experiment, rec, positions, result.metrics_json, control.trajectory
    )
    payload["summary"] = summary_lines(control.metrics)
    payload["path"] = None if result.path is None else (out_label or str(result.path))
    payload["note"] = note
    payload["timings"] = result.timings
    payload["task"] = named
    return payload


def replay_positions(experiment: Any, effector: np.ndarray) -> tuple[Any, str | None]:
    """The exploitation run's mass positions (rows, masses, 2), re-run deterministically.

    Returns ``(positions or None, note)``: None when the re-run's end-effector path is not the
    recorded one bit for bit (then the network is drawn at rest; the note says why).
    """
    from lmorph.control import run_control
    from lmorph.growth import grow_network

    network = grow_network(experiment)
    try:
        control = run_control(
            network,
            experiment.control,
            experiment.physics,
            experiment.config.seed,
            trajectory=experiment.trajectory(),
            record_positions=True,
        )
    except LmorphError as exc:
        return None, f"masses not animated: the replay failed ({exc})"
    ex = control.exploitation
    if ex is None or getattr(ex, "positions", None) is None:
        return None, "masses not animated: the replay recorded no positions"
    eff = np.asarray(ex.effector)
    if eff.shape != effector.shape or not np.array_equal(eff, effector):
        return None, "masses not animated: the replay does not match the recording"
    return np.asarray(ex.positions), None


def _frames(time: np.ndarray) -> np.ndarray:
    """Row indices of the animation frames: FPS per simulated second, at most MAX_FRAMES."""
    if len(time) == 0:
        return np.zeros(0, dtype=np.int64)
    span = float(time[-1] - time[0])
    n = int(min(MAX_FRAMES, max(2, span * FPS)))
    want = np.linspace(time[0], time[-1], n)
    idx = np.searchsorted(time, want)
    return np.unique(np.clip(idx, 0, len(time) - 1))


def _bucket_max(t: np.ndarray, y: np.ndarray, n: int) -> tuple[list, list]:
    """At most ``n`` points of (t, y), each the maximum of its bucket (spikes survive)."""
    if len(t) <= n:
        return t.tolist(), y.tolist()
    edges = np.linspace(0, len(t), n + 1).astype(np.int64)
    starts = edges[:-1]
    ymax = np.maximum.reduceat(np.where(np.isfinite(y), y, np.inf), starts)
    return t[starts].tolist(), ymax.tolist()


def _r(a: np.ndarray, digits: int = 4) -> list:
    return np.round(np.asarray(a, dtype=np.float64), digits).tolist()


def animation_payload(
    network: Any,
    experiment: Any,
    rec: dict[str, Any],
    positions: Any,
    metrics: dict[str, Any],
    trajectory: Any,
) -> dict[str, Any]:
    """What the Run view animates: frames (time, angles, effector, mass positions), the target
    path, the error over time, blows, the phase schedule, the metrics and the network."""
    time = np.asarray(rec["time"], dtype=np.float64)
    eff = rec["effector"]
    idx = _frames(time) if eff is not None else np.zeros(0, dtype=np.int64)
    frames: dict[str, Any] = {"time": _r(time[idx], 5)}
    if eff is not None:
        frames["angles"] = _r(np.asarray(rec["angles"])[idx], 6)
        frames["effector"] = _r(np.asarray(eff)[idx])
        frames["target"] = _r(np.asarray(rec["target"])[idx])
    frames["positions"] = None if positions is None else _r(np.asarray(positions)[idx], 3)
    error: dict[str, Any] = {}
    if eff is not None and len(time):
        eff = np.asarray(eff, dtype=np.float64)
        shape_err = np.asarray(trajectory.distance(eff))
        phase_err = np.hypot(*(eff - np.asarray(rec["target"], dtype=np.float64)).T)
        t_s, shape_s = _bucket_max(time, shape_err, ERROR_POINTS)
        _, phase_s = _bucket_max(time, phase_err, ERROR_POINTS)
        error = {"time": t_s, "shape": shape_s, "phase": phase_s}
    arm = experiment.growth_file.arm
    return {
        "network": network.to_json(),
        "arm": {**arm.geometry().to_json()},
        "target_path": _r(trajectory.dense(256)),
        "frames": frames,
        "error": error,
        "metrics": metrics,
        "blows": metrics.get("blows", []),
        "schedule": metrics.get("schedule", {}),
        "lost_control": metrics.get("lost_control"),
        "config": experiment.to_toml(),
    }


# ------------------------------------------------------------------------------ results
def folder_kind(path: Path) -> str | None:
    """``run``, ``study``, ``evolution`` or None for an ordinary folder."""
    if not path.is_dir():
        return None
    if (path / "history.jsonl").is_file() or (path / "best" / "experiment.toml").is_file():
        return "evolution"
    summary = _read_json(path / "summary.json")
    if isinstance(summary, dict) and "generations" in summary:
        return "evolution"
    if (path / "results.jsonl").is_file() or (path / "study.json").is_file():
        return "study"
    if (path / "meta.json").is_file() and (path / "network.json").is_file():
        return "run"
    if (path / "metrics.json").is_file() and (path / "recording.npz").is_file():
        return "run"
    return None


def _read_json(path: Path) -> Any:
    from lmorph.io.fileio import read_json

    try:
        return read_json(path, "JSON file")
    except LmorphError:  # missing, damaged, a FIFO or device: shown as absent
        return None


def _read_jsonl(path: Path, limit: int = 20_000) -> tuple[list[dict], int]:
    from lmorph.io.fileio import check_regular

    rows: list[dict] = []
    bad = 0
    try:
        check_regular(path, "results file", ConfigError)  # a FIFO would block the server
        with path.open(encoding="utf-8") as f:
            for line in f:
                line = line.strip()
                if not line:
                    continue
                try:
                    row = json.loads(line)
                except ValueError:
                    bad += 1
                    continue
                if isinstance(row, dict) and len(rows) < limit:
                    rows.append(row)
    except (OSError, LmorphError):
        return [], 0
    return rows, bad


def open_run(path: Path, rel: str) -> dict[str, Any]:
    """A run directory's meta, metrics, network and recording, ready for the Run view.

    The masses' positions are not in ``recording.npz``; the Run view asks for
    :func:`replay_run` next.
    """
    from lmorph.network import Network

    meta = _read_json(path / "meta.json") or {}
    metrics = _read_json(path / "metrics.json")
    if metrics is None:
        raise ConfigError(f"{rel}: no metrics.json (status: {meta.get('status', 'unknown')})")
    network = Network.load(path / "network.json")
    experiment = load_run_config(path, rel)
    from lmorph.io.fileio import check_regular

    check_regular(path / "recording.npz", "recording", ConfigError)
    try:
        z = np.load(path / "recording.npz")
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{rel}/recording.npz: cannot read: {exc}") from None
    with z:
        rec: dict[str, np.ndarray | None] = {
            k: np.asarray(z[k]) for k in ("time", "angles", "effector", "target") if k in z
        }
    if "time" not in rec:
        raise ConfigError(f"{rel}/recording.npz: no time array")
    for k in ("angles", "effector", "target"):
        rec.setdefault(k, None)
    payload = animation_payload(network, experiment, rec, None, metrics, experiment.trajectory())
    payload["summary"] = None
    payload["meta"] = meta
    payload["path"] = rel
    payload["note"] = None
    payload["task"] = _run_task(meta.get("task"))
    return payload


def _run_task(task: Any) -> dict[str, Any] | None:
    """The task a run directory's ``meta.json`` names (``{"name", "kind", "config"}``), or None
    (a run of the file's experiment, or a meta.json without a readable task)."""
    if not isinstance(task, dict):
        return None
    name, kind, config = task.get("name"), task.get("kind"), task.get("config")
    if not isinstance(name, str) or not isinstance(kind, str):
        return None
    return {"name": name, "kind": kind, "config": config if isinstance(config, dict) else {}}


def load_run_config(path: Path, rel: str) -> Any:
    """A run directory's ``config.toml`` as an experiment (``lmorph run RUN/config.toml``)."""
    from lmorph.config import load_experiment

    return load_experiment(path / "config.toml")


def replay_run(path: Path, rel: str, progress: Progress | None = None) -> dict[str, Any]:
    """The mass positions of a run directory's exploitation run (frames of :func:`open_run`)."""
    from lmorph.io.fileio import check_regular

    experiment = load_run_config(path, rel)
    check_regular(path / "recording.npz", "recording", ConfigError)
    with np.load(path / "recording.npz") as z:
        time = np.asarray(z["time"])
        eff = np.asarray(z["effector"])
    positions, note = replay_positions(experiment, eff)
    idx = _frames(time)
    return {"positions": None if positions is None else _r(positions[idx], 3), "note": note}


def open_study(path: Path, rel: str) -> dict[str, Any]:
    """A study folder: its summary (rates, comparisons), rows and variants."""
    summary = _read_json(path / "summary.json")
    study = _read_json(path / "study.json")
    rows, bad = _read_jsonl(path / "results.jsonl")
    variants = sorted((study or {}).get("variants", {}) or {})
    return {
        "path": rel,
        "summary": summary,
        "study": {k: v for k, v in (study or {}).items() if k != "variants"},
        "variants": variants,
        "rows": rows,
        "bad_rows": bad,
        "report": (path / "report.html").is_file(),
        "task_table": study_task_table(summary),
    }


def study_experiment(path: Path, rel: str, variant: str, seed: int) -> dict[str, Any]:
    """A grown row's experiment file: the study's variant experiment with the row's seed (what
    ``lmorph run --seed SEED`` reproduces, docs/study.md)."""
    import tomli_w

    study = _read_json(path / "study.json")
    tables = (study or {}).get("variants", {}) or {}
    if variant not in tables:
        raise ConfigError(f"{rel}/study.json: no variant {variant!r}")
    table = dict(tables[variant])
    table["seed"] = _check_seed(seed)
    text = f"# variant {variant!r} of the study {rel}, seed {seed}\n" + tomli_w.dumps(table)
    return {"text": text, "source": f"{rel}/{variant}-{seed}.toml"}


def _scalar(v: Any) -> float | None:
    """A number from a fitness field that may be a number, a list or a dict."""
    if isinstance(v, bool):
        return float(v)
    if isinstance(v, int | float):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, list | tuple) and v:
        return _scalar(v[0])
    if isinstance(v, dict):
        for key in ("fitness", "value", "score", "success", "success_rate"):
            if key in v:
                return _scalar(v[key])
        for item in v.values():
            s = _scalar(item)
            if s is not None:
                return s
    return None


def open_evolution(path: Path, rel: str) -> dict[str, Any]:
    """An ``lmorph evolve`` folder, read tolerantly: whatever of summary.json, history.jsonl and
    best/experiment.toml is there (the format is young; absent parts are reported as absent)."""
    summary = _read_json(path / "summary.json")
    rows, bad = _read_jsonl(path / "history.jsonl", limit=100_000)
    per_gen: dict[int, list[float]] = {}
    for row in rows:
        gen = row.get("generation")
        fit = _scalar(row.get("fitness"))
        if isinstance(gen, int) and fit is not None:
            per_gen.setdefault(gen, []).append(fit)
    curve = [
        {
            "generation": g,
            "best": max(v),
            "median": float(np.median(v)),
            "worst": min(v),
            "n": len(v),
        }
        for g, v in sorted(per_gen.items())
    ]
    best_rows = sorted(
        (r for r in rows if _scalar(r.get("fitness")) is not None),
        key=lambda r: -(_scalar(r.get("fitness")) or 0.0),
    )[:20]
    best_toml = path / "best" / "experiment.toml"
    try:  # is_file: a regular file (a FIFO would block)
        best_text = best_toml.read_text(encoding="utf-8") if best_toml.is_file() else None
    except (OSError, UnicodeDecodeError):
        best_text = None
    return {
        "path": rel,
        "summary": summary,
        "curve": curve,
        "best_rows": best_rows,
        "evaluations": len(rows),
        "bad_rows": bad,
        "best_experiment": None if best_text is None else f"{rel}/best/experiment.toml",
        "best_text": best_text,
        "report": (path / "report.html").is_file(),
        "missing": [
            name
            for name in ("summary.json", "history.jsonl", "best/experiment.toml")
            if not (path / name).is_file()
        ],
    }


def resolved_toml(
    text: str, source: str, seed: int | None = None, task: dict[str, Any] | None = None
) -> str:
    """The resolved experiment, every default (and a task's overrides) filled in
    (``config.toml`` of a run)."""
    return build(text, source, seed, task).to_toml()


def default_text() -> str:
    """The embedded default experiment's file text (the paper's, ``lmorph run`` without a file)."""
    from importlib import resources

    return resources.files("lmorph").joinpath("data/paper.toml").read_text(encoding="utf-8")


def run_file(
    text: str,
    source: str,
    out: str,
    out_label: str,
    base: str | None = None,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """``lmorph study FILE -o OUT`` or ``lmorph evolve FILE -o OUT`` of a study or evolution
    file's text (its kind says which), serially in this process, reporting each network kept
    (a study: ``{"phase": "networks", "done", "total", "t"}``) or generation ended (an
    evolution: ``{"phase": "generations", ...}``); an earlier run of the same file in ``out``
    resumes, as the CLI's does. ``base`` is the file's folder (its relative paths).

    Returns ``{"kind": "study" | "evolution", "path": out_label}``.
    """
    import time

    from lmorph.evolve.config import build_evolution
    from lmorph.evolve.search import run_evolution
    from lmorph.study.config import build_study
    from lmorph.study.runner import plan, run_study

    started = time.perf_counter()
    table = parse_text(text, source)
    kind = table_kind(table)
    base_dir = None if base is None else Path(base)

    def tell(phase: str, done: int, total: int) -> None:
        if progress is not None:
            t = time.perf_counter() - started
            progress({"phase": phase, "done": done, "total": total, "t": t})

    if kind == "study":
        study = build_study(table, source, base_dir)
        total, kept = len(plan(study)), [0]

        def on_row(row: dict[str, Any]) -> None:
            kept[0] += 1
            tell("networks", kept[0], total)

        tell("networks", 0, total)
        run_study(study, out, progress=False, on_row=on_row)
    elif kind == "evolution":
        from lmorph.evolve.facade import check_installed

        check_installed()
        evo = build_evolution(table, source, base_dir)
        generations = evo.settings.generations
        tell("generations", 0, generations)
        run_evolution(
            evo,
            out,
            progress=False,
            on_generation=lambda g: tell("generations", g + 1, generations),
        )
    else:
        an = "an" if str(kind)[:1] in "aeiou" else "a"
        raise ConfigError(f"{source}: {an} {kind} file, not a study or evolution file")
    return {"kind": kind, "path": out_label}


#: The operations a worker process may run, by name (no other code is ever called).
def _validate_op(
    text: str, source: str, base: str | None = None, progress: Progress | None = None
) -> dict[str, Any]:
    return validate(text, source, base)


def _set_op(text: str, key: str, value: object, progress: Progress | None = None) -> dict:
    return {"text": set_value(text, key, value)}


def _resolved_op(
    text: str,
    source: str,
    seed: int | None = None,
    task: dict[str, Any] | None = None,
    progress: Progress | None = None,
) -> dict[str, Any]:
    return {"text": resolved_toml(text, source, seed, task)}


OPS: dict[str, Callable[..., dict[str, Any]]] = {
    "validate": _validate_op,
    "set": _set_op,
    "resolved": _resolved_op,
    "derive": derive_view,
    "grow": grow_view,
    "run": run_view,
    "replay": replay_run,
    "run_file": run_file,
}
