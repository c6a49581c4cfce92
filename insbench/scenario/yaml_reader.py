"""A bounded, strict YAML reader for scenario files (PyYAML's safe loader underneath).

What it refuses, each with one line naming the line of the file (and, for a number, its
field: ``line 4: analysis.seed: an integer of more than 20 digits``):

* documents larger than ``MAX_BYTES``, nesting deeper than ``MAX_DEPTH`` levels (checked
  while composing, before Python's recursion limit is near);
* alias expansion: the document as the validator would see it, with every alias expanded,
  may hold at most ``MAX_NODES`` nodes (an "alias bomb" is refused in milliseconds, from
  the composed graph, without building it); an alias that contains itself is refused;
* a key given twice in one mapping (both lines named); YAML merge keys (``<<``) keep
  their meaning, explicit keys overriding merged ones;
* numbers that YAML 1.1 reads as something else than they look (floats with an unsigned
  exponent, ``1e6``, are read as floats, as YAML 1.2 does): zero-padded (``0024``
  is octal 20) and sexagesimal (``1:30`` is 90); integers of more than ``MAX_DIGITS``
  digits.
"""

import re

import yaml

MAX_BYTES = 1 << 20  #: a scenario is a page of text; 1 MiB is far beyond any real one
MAX_DEPTH = 64  #: scenario nesting is below 12 levels (repeats of repeats included)
MAX_NODES = 100_000  #: nodes after alias expansion
MAX_DIGITS = 20  #: an int64 has 19 digits

_INT = "tag:yaml.org,2002:int"
_FLOAT = "tag:yaml.org,2002:float"
_ZERO_PADDED = re.compile(r"^[-+]?0[0-9_]+$")
_SEXAGESIMAL = re.compile(r"^[-+]?[0-9][0-9_]*(:[0-5]?[0-9])+(\.[0-9_]*)?$")


class YamlLimitError(ValueError):
    """A document the reader refuses; the message is one line."""


def _line(node):
    return f"line {node.start_mark.line + 1}"


class _Loader(yaml.SafeLoader):
    """SafeLoader with a depth limit while composing, reading floats as YAML 1.2 does."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise YamlLimitError(f"line {mark.line + 1}: nested deeper than {MAX_DEPTH} levels")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


# YAML 1.1 (PyYAML) wants a sign in the exponent, so 1e-3 is a float but 1e6 and 2.5e3 are
# strings; read them as YAML 1.2 and every other language do.  Tried after the 1.1 resolvers.
_Loader.add_implicit_resolver(
    _FLOAT, re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


def _check(node, depth, memo, active, path=()):
    """Expanded size of ``node``; raises YamlLimitError on the first problem.  ``path``: the
    keys and indices that lead to ``node`` (a scalar's refusal names its field by them)."""
    key = id(node)
    if key in memo:
        return memo[key]
    if key in active:
        raise YamlLimitError(f"{_line(node)}: an alias refers to a node that contains it")
    if depth > MAX_DEPTH:
        raise YamlLimitError(f"{_line(node)}: nested deeper than {MAX_DEPTH} levels "
                             f"(with aliases expanded)")
    active.add(key)
    if isinstance(node, yaml.ScalarNode):
        _check_scalar(node, path)
        n = 1
    elif isinstance(node, yaml.SequenceNode):
        n = 1 + sum(_check(c, depth + 1, memo, active, path + (str(i),))
                    for i, c in enumerate(node.value))
    else:
        seen = {}
        n = 1
        for k, v in node.value:
            if isinstance(k, yaml.ScalarNode) and k.tag != "tag:yaml.org,2002:merge":
                if k.value in seen:
                    raise YamlLimitError(f"{_line(k)}: key {k.value!r} given twice (lines "
                                         f"{seen[k.value]} and {k.start_mark.line + 1})")
                seen[k.value] = k.start_mark.line + 1
            inner = path + ((k.value,) if isinstance(k, yaml.ScalarNode)
                            and k.tag != "tag:yaml.org,2002:merge" else ())
            n += _check(k, depth + 1, memo, active, path) + _check(v, depth + 1, memo, active, inner)
    active.discard(key)
    if n > MAX_NODES:
        raise YamlLimitError(f"{_line(node)}: more than {MAX_NODES} values with aliases "
                             f"expanded (an alias bomb?)")
    memo[key] = n
    return n


def _check_scalar(node, path):
    """Refuse a number YAML reads as something else than it looks, naming its line and its
    field (``line 4: analysis.seed: ...``)."""
    v = node.value
    at = _line(node) + (f": {'.'.join(path)}" if path else "")
    if node.tag == _INT:
        if _ZERO_PADDED.match(v):
            raise YamlLimitError(f"{at}: zero-padded number {v!r} (YAML reads it as "
                                 f"octal); write it without leading zeros")
        if len(v.lstrip("+-").replace("_", "")) > MAX_DIGITS:
            raise YamlLimitError(f"{at}: an integer of more than {MAX_DIGITS} digits")
    if node.tag in (_INT, _FLOAT) and _SEXAGESIMAL.match(v):
        raise YamlLimitError(f"{at}: {v!r} is a base-60 number in YAML "
                             f"({v.replace(':', ' ')}); write a plain number")


def load(text):
    """The Python value of one YAML document ``text`` (str), or None for an empty one.

    Raises YamlLimitError for what the module docstring lists, ``yaml.YAMLError`` for
    syntax errors."""
    if len(text.encode("utf-8")) > MAX_BYTES:
        raise YamlLimitError(f"larger than {MAX_BYTES // 1024} KiB")
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check(node, 0, {}, set())
        return loader.construct_document(node)
    except RecursionError:
        raise YamlLimitError(f"nested too deeply to read (over {MAX_DEPTH} levels)") from None
    finally:
        loader.dispose()
