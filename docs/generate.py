"""Write the generated reference pages of the user guide from their one source each:

* ``docs/reference/scenario.md`` from the scenario's JSON Schema (``insbench schema``:
  every section and field, its type, default, bounds and description);
* ``docs/reference/cli.md`` from the command line's parser (``insbench COMMAND --help``).

    python docs/generate.py          # rewrite them
    python docs/generate.py --check  # exit 1 if a committed page differs (the tests do this)
"""

import argparse
import io
import json
from contextlib import redirect_stdout
from pathlib import Path
import sys

ROOT = Path(__file__).resolve().parents[1]
PAGES = {"scenario": ROOT / "docs/reference/scenario.md", "cli": ROOT / "docs/reference/cli.md"}


def _type(prop, defs):
    """A field's type in words, its $refs named as links to their sections."""
    if "$ref" in prop:
        name = prop["$ref"].rsplit("/", 1)[1]
        return f"[{name}](#{name.lower()})"
    for union in ("anyOf", "oneOf"):
        if union in prop:
            return " or ".join(_type(p, defs) for p in prop[union])
    if "const" in prop:
        return f"`{json.dumps(prop['const'])}`"
    if "enum" in prop:
        return " \\| ".join(f"`{json.dumps(v)}`" for v in prop["enum"])
    kind = prop.get("type", "any")
    if kind == "array":
        items = prop.get("items") or (prop.get("prefixItems") and {"anyOf": prop["prefixItems"]}) or {}
        return f"list of {_type(items, defs)}" if items else "list"
    if kind == "object" and "additionalProperties" in prop and isinstance(prop["additionalProperties"], dict):
        return f"mapping to {_type(prop['additionalProperties'], defs)}"
    return {"null": "none"}.get(kind, kind)


def _bounds(prop):
    out = []
    for key, sign in (("minimum", ">="), ("exclusiveMinimum", ">"), ("maximum", "<="),
                      ("exclusiveMaximum", "<"), ("minItems", "items >="), ("maxItems", "items <=")):
        for p in [prop] + prop.get("anyOf", []):
            if key in p:
                out.append(f"{sign} {p[key]:g}" if isinstance(p[key], (int, float)) else f"{sign} {p[key]}")
    return ", ".join(dict.fromkeys(out))


def _cell(text):
    return str(text).replace("|", "\\|").replace("\n", " ")


def _table(model, defs):
    lines = ["| field | type | default | bounds | what it is |", "|---|---|---|---|---|"]
    required = set(model.get("required", ()))
    for name, prop in model.get("properties", {}).items():
        default = "required" if name in required else (f"`{json.dumps(prop['default'])}`" if "default" in prop else "")
        lines.append(f"| `{name}` | {_cell(_type(prop, defs))} | {_cell(default)} | {_bounds(prop)} | "
                     f"{_cell(prop.get('description', ''))} |")
    return lines


def scenario_page():
    from insbench.scenario.schema import Scenario
    schema = Scenario.model_json_schema()
    defs = schema.get("$defs", {})
    out = ["# Scenario reference", "",
           "Generated from the scenario's JSON Schema (`insbench schema`) by `docs/generate.py`:",
           "every section and field a scenario file may hold, its type, its default, its bounds",
           "and what it is. Units are in the key names (`_deg`, `_h`, `_kn`, `_dph`, `_ug`, ...).",
           "The reasons for each bound are beside it in `insbench/scenario/fields.py`.", "",
           "## Scenario", "", *_table(schema, defs), ""]
    for name in sorted(defs):
        model = defs[name]
        out += [f"## {name}", "", _cell(model.get("description", "")).strip(), ""]
        out += (_table(model, defs) if "properties" in model else [f"Type: {_type(model, defs)}"]) + [""]
    return "\n".join(out)


def cli_page():
    from insbench import cli
    parser = cli.parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    out = ["# Command-line reference", "",
           "Generated from the command line's parser (`insbench COMMAND --help`) by",
           "`docs/generate.py`. Every command exits 0 when done, 1 for a failed `check`, 2 for a",
           "user's mistake (one line, nothing written), and as `docs/scenarios.md` lists otherwise.", ""]
    for name, p in sub.choices.items():
        p.formatter_class = lambda prog: __import__("argparse").HelpFormatter(prog, width=90)
        out += [f"## insbench {name}", "", "```text", p.format_help().rstrip(), "```", ""]
    return "\n".join(out)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--check", action="store_true", help="exit 1 if a committed page is stale")
    args = ap.parse_args(argv)
    stale = []
    for name, make in (("scenario", scenario_page), ("cli", cli_page)):
        text = make() + "\n"
        if args.check:
            if not PAGES[name].is_file() or PAGES[name].read_text() != text:
                stale.append(str(PAGES[name]))
        else:
            PAGES[name].write_text(text)
    if stale:
        print(f"stale: {', '.join(stale)} (python docs/generate.py rewrites them)", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
