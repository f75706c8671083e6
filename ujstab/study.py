"""Parameter studies: one chart per value (or pair of values) of one or two model keys.

A study file is a config with a ``[vary]`` table::

    name = "study_damping"
    base = "fig2.toml"            # a config file (beside this file, or from the current
                                  # directory), or the [model]/[sweep]/... tables inline
    [sweep]                       # optional: keys that replace the base's (here a coarser grid)
    omega = [0.05, 6.0, 200]
    [vary]
    zeta = [0.0, 0.005, 0.01, 0.02]

Tables of the study file are merged key by key over the base's. The varied keys are keys of
the model table ([model], or [physical] with ``shaft1.length`` etc. for its shafts). For a
chain of shafts (docs/theory.md §13) a key of one shaft's or one joint's table is named by its
number, counted from the driven end: ``joint.2.phase_deg``, ``shaft.3.length`` (in TOML
``joint.2.phase_deg = [90.0, 112.5]`` under [vary]). Every value combination becomes a full
:class:`ujstab.config.Config`, validated before anything is computed; an error names the
study file and the key, e.g. ``vary.zeta``.
"""

import itertools
import math
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path

from . import config as cfg
from .chain_config import is_chain_table
from .errors import ConfigError

_STUDY_KEYS = ("name", "title", "base", "vary", "probes") + cfg._TOP_KEYS[2:]
_MODEL_VARY = tuple(k for k in cfg.DEFAULTS["model"] if k != "elements")
_PHYSICAL_VARY = tuple(k for k in cfg.DEFAULTS["physical"] if k not in ("shaft1", "shaft2")) \
    + tuple(f"{s}.{k}" for s in ("shaft1", "shaft2") for k in cfg.DEFAULTS["shaft"]
            if k != "elements")
SYMBOLS = {"zeta": "ζ", "lambda": "λ", "gamma2": "γ2", "mu2": "μ2", "nu1": "ν1", "nu2": "ν2",
           "theta2": "ϑ2", "length_ratio": "l2/l1", "inertia_ratio": "J-ratio",
           "rigidity_ratio": "k-ratio", "yoke_inertia": "J_d [kg·m²]"}
"""How a varied key is written on the study chart."""

_CHAIN_VARY = {  # (table of the chain, shaft or joint) -> the keys of one of its tables
    ("model", "shaft"): ("gamma", "mu", "length_ratio", "inertia_ratio", "rigidity_ratio",
                         "nu", "theta"),
    ("model", "joint"): ("alpha", "alpha_deg", "phase", "phase_deg", "lambda"),
    ("physical", "shaft"): ("length", "outer_diameter", "inner_diameter", "shear_modulus",
                            "density", "a", "b"),
    ("physical", "joint"): ("alpha", "alpha_deg", "phase", "phase_deg", "yoke_inertia"),
}
_CHAIN_TOP_VARY = {"model": ("zeta",), "physical": ()}
_CHAIN_SYMBOLS = {"alpha": "α", "alpha_deg": "α [°]", "phase": "ψ", "phase_deg": "ψ [°]",
                  "lambda": "λ", "gamma": "γ", "mu": "μ", "nu": "ν", "theta": "ϑ"}
_SAME_QUANTITY = {"alpha": "alpha_deg", "alpha_deg": "alpha", "phase": "phase_deg",
                  "phase_deg": "phase"}


@dataclass(frozen=True)
class Variant:
    """One chart of a study: the values of the varied keys, its folder name and config."""

    values: tuple
    label: str
    config: cfg.Config


@dataclass(frozen=True)
class Study:
    """A validated study file. ``base`` is the config without [vary]; ``keys`` the varied keys
    (one or two) and ``values`` their value lists; ``variants`` every combination, the first
    key varying slowest. ``probes`` are the Eq. 26 line labels whose tongues are reported."""

    name: str
    title: str | None
    base: cfg.Config
    keys: tuple
    values: tuple
    variants: tuple
    probes: tuple | None = None
    source: str | None = None

    @property
    def compute(self):
        return self.base.compute

    def to_toml(self):
        """The resolved study: the base config written out whole, plus [vary]."""
        out = self.base.to_toml()
        out["name"] = self.name
        if self.title is not None:
            out["title"] = self.title
        else:
            out.pop("title", None)
        vary = {}
        for key, values in zip(self.keys, self.values):
            table = vary
            *parents, last = key.split(".")
            for part in parents:
                table = table.setdefault(part, {})
            table[last] = list(values)
        out["vary"] = vary
        if self.probes is not None:
            out["probes"] = list(self.probes)
        return out

    def with_grid(self, nx, ny):
        """A copy whose charts all have ``nx`` Ω points and ``ny`` y points."""
        variants = tuple(replace(v, config=cfg.with_grid(v.config, nx, ny))
                         for v in self.variants)
        return replace(self, base=cfg.with_grid(self.base, nx, ny), variants=variants)


def value_text(value):
    """A varied value as written in folder names and on charts: shortest exact-enough form."""
    return f"{value:.12g}"


def _flatten(table, prefix=""):
    out = {}
    for key, value in table.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[prefix + key] = value
    return out


def _merge(base, over):
    """``over`` merged key by key into a copy of ``base`` (tables recursively)."""
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def _read_toml(path, what):
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot read the {what} ({exc.strerror})", path=path) from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"not UTF-8 text (byte {exc.start})", path=path) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"not valid TOML ({exc})", path=path) from None


def _base_path(path, base):
    """The base config file: beside the study file, else from the current directory."""
    fail = ConfigError
    if not (isinstance(base, str) and base):
        raise fail(f"must be the path of a config file, got {base!r}", path=path, key="base")
    beside = Path(path).parent / base
    for candidate in (beside, Path(base)):
        if candidate.is_file():
            return candidate
    raise fail(f"no such config file: {base!r} (looked beside the study file, {beside}, and "
               "in the current directory)", path=path, key="base")


def _vary_values(path, key, values):
    where = f"vary.{key}"
    if not isinstance(values, list) or not values:
        raise ConfigError(f"must be a list of values, e.g. [0.0, 0.01, 0.02], got {values!r}",
                          path=path, key=where)
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ConfigError(f"every value must be a finite number, got {v!r}", path=path,
                              key=where)
    labels = [value_text(float(v)) for v in values]
    if len(set(labels)) != len(labels):
        raise ConfigError(f"lists a value twice: {values!r}", path=path, key=where)
    return tuple(float(v) for v in values)


def parse_study(data, path=None):
    """Validate a TOML-decoded study file (``path`` locates ``base`` and labels errors)."""
    path = Path(path) if path is not None else None
    unknown = [k for k in data if k not in _STUDY_KEYS]
    if unknown:
        raise ConfigError(f"unknown key; allowed keys: {', '.join(_STUDY_KEYS)}", path=path,
                          key=unknown[0])
    vary = data.get("vary")
    if not isinstance(vary, dict) or not vary:
        raise ConfigError("missing: a study needs a [vary] table with one or two model keys "
                          "and their values, e.g. zeta = [0.0, 0.01]", path=path, key="vary")
    over = {k: v for k, v in data.items() if k not in ("base", "vary", "probes")}
    if "base" in data:
        base_file = _base_path(path, data["base"])
        base_data = _read_toml(base_file, "base config")
        cfg.parse_config(base_data, base_file)  # the base must be valid on its own
        merged = _merge(base_data, over)
    else:
        merged = over
    name = data.get("name", None if path is None else path.stem)
    merged["name"] = name
    merged.pop("title", None)
    title = data.get("title", None if "base" not in data else base_data.get("title"))
    if title is not None:
        merged["title"] = title
    base = cfg.parse_config(merged, path)
    if base.sweep is None:
        raise ConfigError("missing; a study needs a [sweep] table (inline or in the base)",
                          path=path, key="sweep")

    table = "physical" if "physical" in merged else "model"
    chain = is_chain_table(merged.get(table))
    allowed = _PHYSICAL_VARY if table == "physical" else _MODEL_VARY
    flat = _flatten(vary)
    if not 1 <= len(flat) <= 2:
        raise ConfigError(f"must name one or two keys to vary, got {len(flat)}", path=path,
                          key="vary")
    for key in flat:
        if chain:
            _check_chain_key(path, key, base, table)
            continue
        if key not in allowed:
            raise ConfigError(f"cannot vary {key!r}: the keys of [{table}] that can be varied "
                              f"are {', '.join(allowed)}", path=path, key=f"vary.{key}")
        if key == "length_ratio" and base.sweep.y_name == "length_ratio":
            raise ConfigError("the sweep already varies length_ratio along its y axis",
                              path=path, key="vary.length_ratio")
    keys = tuple(flat)
    values = tuple(_vary_values(path, k, flat[k]) for k in keys)

    variants = []
    for combo in itertools.product(*values):
        data_v = _merge(merged, {})
        model = dict(data_v.get(table, {}))
        data_v[table] = model
        for key, value in zip(keys, combo):
            if chain and "." in key:
                _set_chain_value(model, key, value)
                continue
            target = model
            *parents, last = key.split(".")
            for part in parents:
                target[part] = dict(target.get(part, {}))
                target = target[part]
            target[last] = value
        text = ", ".join(f"{symbol(k)} = {value_text(v)}" for k, v in zip(keys, combo))
        data_v["title"] = f"{title or name}: {text}"
        try:
            conf = cfg.parse_config(data_v, path)
        except ConfigError as exc:
            shown = ", ".join(f"{k} = {value_text(v)}" for k, v in zip(keys, combo))
            raise ConfigError(f"with {shown}: {exc.key or ''}: {exc.message}", path=path,
                              key=f"vary.{keys[0]}" if len(keys) == 1 else "vary") from None
        label = "_".join(f"{k}={value_text(v)}" for k, v in zip(keys, combo))
        variants.append(Variant(combo, label, conf))

    probes = data.get("probes")
    if probes is not None and not (isinstance(probes, list) and probes
                                   and all(isinstance(p, str) and p for p in probes)):
        raise ConfigError(f"must be a list of Eq. 26 line labels such as \"S11\", got "
                          f"{probes!r}", path=path, key="probes")
    return Study(name, title, base, keys, values, tuple(variants),
                 None if probes is None else tuple(probes),
                 None if path is None else str(path))


def symbol(key):
    """How a varied key is written on charts: ``SYMBOLS``, or "joint 2 ψ [°]" for a key of one
    table of a chain."""
    if key.count(".") == 2 and key.split(".")[0] in ("shaft", "joint"):
        kind, number, leaf = key.split(".")
        return f"{kind} {number} {_CHAIN_SYMBOLS.get(leaf, leaf)}"
    return SYMBOLS.get(key, key)


def _check_chain_key(path, key, base, table):
    """A varied key of a chain's model table: ``zeta`` ([model]) or ``shaft.N.KEY`` /
    ``joint.N.KEY`` (N counted from the driven end), not one the sweep's y axis already sets.
    """
    spec = base.model
    parts = key.split(".")
    counts = {"shaft": len(spec.shafts), "joint": len(spec.joints)}
    ok = key in _CHAIN_TOP_VARY[table] or (
        len(parts) == 3 and parts[0] in counts and parts[1].isdigit()
        and 1 <= int(parts[1]) <= counts[parts[0]]
        and parts[2] in _CHAIN_VARY[(table, parts[0])])
    if not ok:
        names = ", ".join(_CHAIN_TOP_VARY[table] + tuple(
            f"{kind}.N.{{{','.join(_CHAIN_VARY[(table, kind)])}}}" for kind in counts))
        raise ConfigError(f"cannot vary {key!r}: a chain's varied keys are {names} "
                          f"(shaft N = 1..{counts['shaft']}, joint N = 1..{counts['joint']}, "
                          "from the driven end)", path=path, key=f"vary.{key}")
    if len(parts) != 3:
        return
    kind, number, leaf = parts[0], int(parts[1]), parts[2]
    axis = "the sweep's y axis already sets"
    if kind == "joint" and leaf.startswith("alpha") and spec.axis in ("all", number):
        raise ConfigError(f"{axis} the angle of joint {number} (give [sweep] joint = k to "
                          "sweep another joint's angle)", path=path, key=f"vary.{key}")
    if kind == "joint" and leaf.startswith("phase") and spec.row == "phase" \
            and spec.joint == number:
        raise ConfigError(f"{axis} the phase of joint {number}", path=path, key=f"vary.{key}")
    if kind == "shaft" and leaf in ("length_ratio", "length") and spec.row == "length_ratio" \
            and spec.shaft == number:
        raise ConfigError(f"{axis} the length of shaft {number}", path=path, key=f"vary.{key}")


def _set_chain_value(model, key, value):
    """Set ``shaft.N.KEY`` / ``joint.N.KEY`` in a copy of the chain's table list; a value in
    degrees replaces one in rad and vice versa (a table may give only one of them)."""
    kind, number, leaf = key.split(".")
    tables = [dict(t) for t in model[kind]]
    target = tables[int(number) - 1]
    target.pop(_SAME_QUANTITY.get(leaf, leaf), None)
    target[leaf] = value
    model[kind] = tables


def load_study(path):
    """Read and validate a study file; raises :class:`ConfigError` on any problem."""
    return parse_study(_read_toml(path, "file"), path)
