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
the model table ([model], or [physical] with ``shaft1.length`` etc. for its shafts). Every
value combination becomes a full :class:`ujstab.config.Config`, validated before anything is
computed; an error names the study file and the key, e.g. ``vary.zeta``.
"""

import itertools
import math
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path

from . import config as cfg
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
    allowed = _PHYSICAL_VARY if table == "physical" else _MODEL_VARY
    flat = _flatten(vary)
    if not 1 <= len(flat) <= 2:
        raise ConfigError(f"must name one or two keys to vary, got {len(flat)}", path=path,
                          key="vary")
    for key in flat:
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
            target = model
            *parents, last = key.split(".")
            for part in parents:
                target[part] = dict(target.get(part, {}))
                target = target[part]
            target[last] = value
        text = ", ".join(f"{SYMBOLS.get(k, k)} = {value_text(v)}" for k, v in zip(keys, combo))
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


def load_study(path):
    """Read and validate a study file; raises :class:`ConfigError` on any problem."""
    return parse_study(_read_toml(path, "file"), path)
