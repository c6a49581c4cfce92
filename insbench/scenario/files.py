"""Scenario files: read (bounded, ``yaml_reader``), ``extends:`` resolved, validated (``schema``).

Bad input raises :class:`~insbench.scenario.schema.ScenarioError` with one line: the file,
the field path, what was expected and what was found.  A file may start from another:
``extends: base.yaml`` (relative to the file) takes the base's content and puts the file's
own on top (mappings merge key by key; a list or a value replaces).
"""

import difflib
import math
from pathlib import Path
import re

import yaml
from pydantic import ValidationError

from insbench import units as u
from insbench.scenario.fields import RENAMED
from insbench.scenario.schema import MAX_LAT_DEG, Scenario, ScenarioDeprecation, ScenarioError

def _describe(value):
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


_TAGS = ("hold", "turn", "turn_by", "swing", "repeat", "accelerate")


def _loc(e):
    return [x for x in e["loc"] if not (isinstance(x, str) and x in _TAGS)]


def _one_line(path, err: ValidationError):
    """The first problem as one line; an unknown key first, with the near miss if any."""
    errors = sorted(err.errors(), key=lambda e: e["type"] != "extra_forbidden")
    e = errors[0]
    loc = _loc(e)
    field = ".".join(str(x) for x in loc)
    extra = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
    if e["type"] == "extra_forbidden":
        missing = [str(_loc(m)[-1]) for m in errors
                   if m["type"] == "missing" and _loc(m)[:-1] == loc[:-1]]
        near = difflib.get_close_matches(str(loc[-1]), missing, n=1)
        hint = f"; did you mean {near[0]!r}?" if near else " (not in the schema; see `insbench schema`)"
        return f"{path}: {field}: unknown key{hint}{extra}"
    msg = e["msg"].replace("Value error, ", "")
    found = "" if e["type"] in ("missing", "value_error") else f", found {_describe(e.get('input'))}"
    return f"{path}: {field + ': ' if field else ''}{msg}{found}{extra}"


#: ``extends:`` chains at most this long (a row extends a base that may extend another)
MAX_EXTENDS = 4


def _read(path):
    """The text of a scenario (or base) file; ScenarioError (one line) if unreadable."""
    from insbench.scenario.yaml_reader import MAX_BYTES
    p = Path(path)
    if not p.exists():
        raise ScenarioError(f"{path}: no such file")
    if not p.is_file():
        raise ScenarioError(f"{path}: is not a file (a directory?)")
    try:
        if p.stat().st_size > MAX_BYTES:
            raise ScenarioError(f"{path}: larger than {MAX_BYTES // 1024} KiB; not a scenario file")
        return p.read_bytes().decode("utf-8")
    except UnicodeDecodeError as e:
        raise ScenarioError(f"{path}: not UTF-8 text (byte {e.start})") from None
    except OSError as e:
        raise ScenarioError(f"{path}: cannot read: {e.strerror}") from None


def load(path):
    """Read and validate a scenario file; raise ScenarioError (one line) on any problem."""
    return loads(_read(path), path)


def _parse(text, path):
    """The mapping of one YAML document (``yaml_reader``: bounded, duplicate keys refused)."""
    from insbench.scenario import yaml_reader
    try:
        data = yaml_reader.load(text)
    except yaml_reader.YamlLimitError as e:
        raise ScenarioError(f"{path}: YAML: {e}") from None
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        raise ScenarioError(f"{path}: YAML error: {where}{e.problem or e}") from None
    except (yaml.YAMLError, ValueError) as e:
        raise ScenarioError(f"{path}: YAML error: {(str(e).splitlines() or [''])[0]}") from None
    if data is None:
        raise ScenarioError(f"{path}: empty file, expected a mapping with name, site, errors, ...")
    if not isinstance(data, dict):
        raise ScenarioError(f"{path}: (top level): expected a mapping, found a "
                            f"{type(data).__name__}")
    _reject_non_finite(data, path, [])
    return data


def _merge(base, over):
    """``over`` on top of ``base``: mappings merge key by key, anything else is replaced."""
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _extended(data, path, chain=()):
    """Resolve ``extends: FILE`` (relative to the file that says it): the base's content with
    this file's on top, recursively, at most ``MAX_EXTENDS`` deep and without cycles."""
    if "extends" not in data:
        return data
    ref = data["extends"]
    if not isinstance(ref, str) or not ref:
        raise ScenarioError(f"{path}: extends: expected the path of a base scenario file, found "
                            f"{_describe(ref)}")
    here = Path(path).parent if path != "<string>" else Path.cwd()
    try:
        base_path = (here / ref).resolve(strict=False)
    except (OSError, RuntimeError) as e:  # a symlink loop (ELOOP), an unreadable link
        raise ScenarioError(f"{path}: extends: {ref}: cannot resolve the path "
                            f"({'a symlink loop' if 'loop' in str(e).lower() else e})") from None
    chain = chain + (Path(path).resolve() if path != "<string>" else path,)
    if base_path in chain:
        raise ScenarioError(f"{path}: extends: {ref} extends this file again (a cycle)")
    if len(chain) > MAX_EXTENDS:
        raise ScenarioError(f"{path}: extends: more than {MAX_EXTENDS} files deep")
    try:
        base = _extended(_parse(_read(base_path), base_path), base_path, chain)
    except ScenarioError as e:  # name the file that extends, then the base's own problem
        raise ScenarioError(f"{path}: extends: {e}") from None
    return _merge(base, {k: v for k, v in data.items() if k != "extends"})


def loads(text, path="<string>"):
    """Parse (``yaml_reader``: bounded, duplicate keys refused), resolve ``extends:``,
    validate, and check the track stays inside the latitude limit; raise ScenarioError
    (one line) on any problem."""
    data = renamed(_extended(_parse(text, path), path), path)
    try:
        sc = Scenario.model_validate(data)
    except ValidationError as e:
        base_of = _extended_by(path) if "name" not in data else []
        if base_of:
            raise ScenarioError(
                f"{path}: a base that scenarios extend, not a scenario (it has no name; "
                f"{len(base_of)} file{'s' if len(base_of) > 1 else ''} extend it, such as "
                f"{base_of[0]}): run one of those") from None
        raise ScenarioError(_one_line(path, e)) from None
    _check_track(sc, path)
    return sc


#: how many files ``_extended_by`` reads at most (the folder of a base and the one above)
MAX_LOOKED_AT = 200
_EXTENDS_LINE = re.compile(r"^extends:\s*['\"]?([^'\"#\s]+)", re.MULTILINE)
_NAME_LINE = re.compile(r"^name:", re.MULTILINE)


def _extended_by(path):
    """The scenario files beside ``path`` or in the folder above it that say ``extends:``
    naming it, read as text (a hint for a user who runs a base file): those with a name
    first, then by path."""
    from insbench.scenario.yaml_reader import MAX_BYTES
    if path == "<string>":
        return []
    target = Path(path).resolve()
    here = target.parent
    found = []
    candidates = sorted(set(here.glob("*.yaml")) | set(here.parent.glob("*.yaml")))
    for f in candidates[:MAX_LOOKED_AT]:
        try:
            text = f.read_text(errors="replace") if f.stat().st_size <= MAX_BYTES else ""
            m = _EXTENDS_LINE.search(text)
            if m and (f.parent / m.group(1)).resolve() == target:
                found.append((_NAME_LINE.search(text) is None, _shown(f)))
        except (OSError, RuntimeError):
            continue
    return [f for _, f in sorted(found)]  # scenarios (with a name) before other bases


def _shown(f):
    """``f`` relative to the working directory where it is below it."""
    try:
        return str(f.relative_to(Path.cwd()))
    except ValueError:
        return str(f)


def renamed(data, path):
    """The scenario mapping with the keys of ``fields.RENAMED`` under their new names and
    units, each old one announced by a ``ScenarioDeprecation`` (one line: file, field, the
    value as read); both names at once is a ScenarioError."""
    import warnings

    def walk(segments, loc):
        if not isinstance(segments, list):
            return segments
        out = []
        for i, seg in enumerate(segments):
            if isinstance(seg, dict):
                seg = dict(seg)
                for (kind, old), (new, factor) in RENAMED.items():
                    if seg.get("type") == kind and old in seg:
                        where = f"{loc}.{i}"
                        if new in seg:
                            raise ScenarioError(f"{path}: {where}: give {new} or the old {old}, not both")
                        value = seg.pop(old)
                        number = isinstance(value, (int, float)) and not isinstance(value, bool)
                        seg[new] = value * factor if number else value
                        warnings.warn(ScenarioDeprecation(
                            f"{path}: {where}.{old} is deprecated, read as {new} = "
                            f"{seg[new]!r} (x {factor:.6g}); rename it"), stacklevel=2)
                if seg.get("type") == "repeat":
                    seg["segments"] = walk(seg.get("segments"), f"{loc}.{i}.segments")
            out.append(seg)
        return out

    motion = data.get("motion")
    if not isinstance(motion, dict) or "heading_segments" not in motion:
        return data
    return {**data, "motion": {**motion, "heading_segments": walk(motion["heading_segments"],
                                                                  "motion.heading_segments")}}


#: spacing [s] of the latitude check along the track; at 60 kn the ship moves 0.017 deg in it
TRACK_CHECK_S = 60.0


def _check_track(sc, path):
    """|lat| <= MAX_LAT_DEG along the whole track (alignment and navigation), not only at
    the start: the NED mechanization fails near the poles; and a gravity grid covers it."""
    if not sc.motion.moves and not (sc.gravity and sc.gravity.files()):
        return
    import numpy as np
    from insbench.truth.trajectory import LAT, LON
    end = (sc.alignment.duration_h + sc.navigation.duration_h) * u.HOUR
    times = np.append(np.arange(0.0, end, TRACK_CHECK_S), end)
    track = sc.trajectory().at(times, max_step=TRACK_CHECK_S)
    if sc.gravity is not None:
        _check_grid_covers(sc, path, times, track[:, LAT], track[:, LON])
    lat = track[:, LAT] / u.DEG
    over = np.abs(lat) > MAX_LAT_DEG
    if over.any():
        k = int(np.argmax(over))
        raise ScenarioError(f"{path}: motion: the track reaches latitude {lat[k]:.3f} deg at "
                            f"t = {times[k] / u.HOUR:.1f} h, beyond +-{MAX_LAT_DEG:g} deg "
                            f"(the NED mechanization divides by cos lat)")


def _check_grid_covers(sc, path, times, lat, lon):
    """Every gravity grid of the scenario covers the track (lat, lon [rad] at ``times``)."""
    import numpy as np
    from insbench.truth.gravity import read_grid
    for key, grid_path in sc.gravity.files().items():
        grid = read_grid(grid_path, f"gravity.{key}")
        inside = grid.covers(lat, lon)
        if not inside.all():
            k = int(np.argmin(inside))
            raise ScenarioError(
                f"{path}: gravity.{key}: {grid_path} does not cover the track: at t = "
                f"{times[k] / u.HOUR:.2f} h the ship is at {lat[k] / u.DEG:.4f} deg, {lon[k] / u.DEG:.4f} deg, "
                f"outside the grid's {grid.lat[0] / u.DEG:g}..{grid.lat[-1] / u.DEG:g} deg latitude, "
                f"{grid.lon[0] / u.DEG:g}..{grid.lon[-1] / u.DEG:g} deg longitude")


def _reject_non_finite(x, path, loc):
    """YAML's .nan/.inf reach floats; say where, before pydantic's less direct message."""
    if isinstance(x, dict):
        for k, v in x.items():
            _reject_non_finite(v, path, loc + [str(k)])
    elif isinstance(x, list):
        for i, v in enumerate(x):
            _reject_non_finite(v, path, loc + [str(i)])
    elif isinstance(x, float) and not math.isfinite(x):
        raise ScenarioError(f"{path}: {'.'.join(loc)}: expected a finite number, found {x}")
