"""Writing scenario dictionaries back to TOML for tests (the standard library only reads TOML)."""
import json
from pathlib import Path


def _fmt(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return repr(v)


def dump_toml(data: dict) -> str:
    """TOML text of ``{section: {key: value}}`` (numbers, strings, booleans and lists of them)."""
    out = []
    for section, table in data.items():
        out.append(f"[{section}]")
        out += [f"{k} = {_fmt(v)}" for k, v in table.items()]
        out.append("")
    return "\n".join(out)


def write_toml(path: Path, data: dict) -> Path:
    path.write_text(dump_toml(data))
    return path
