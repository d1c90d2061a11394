"""A params profile: a YAML file of params.yaml keys, written into params.yaml in place.

Mappings merge key by key (the profile's keys win, params.yaml keeps the rest and its comments);
a `shards` mapping is replaced whole, so a profile's `collect.shards: {}` empties it. The result
must validate as the pipeline's params before params.yaml is written (atomically).
"""

from __future__ import annotations

from pathlib import Path

from minav_core.config import ParamsError, Params, _format_error, read_mapping

REPLACED = {"shards"}  # keys whose mapping is the list of shards: replaced, never merged


def merge(target, overlay: dict) -> None:
    """Write `overlay` into the mapping `target` in place (nested mappings merge, REPLACED keys do not)."""
    for key, value in overlay.items():
        if isinstance(value, dict) and isinstance(target.get(key), dict) and key not in REPLACED:
            merge(target[key], value)
        else:
            target[key] = value


def _plain(node):
    """ruamel's round-trip containers -> plain dicts and lists (for validation)."""
    if isinstance(node, dict):
        return {str(k): _plain(v) for k, v in node.items()}
    if isinstance(node, list):
        return [_plain(v) for v in node]
    return node


def apply_profile(profile: str | Path, params: str | Path = "params.yaml") -> Params:
    """Write the profile's keys into params.yaml (comments kept) once the result validates; -> the params."""
    from pydantic import ValidationError
    from ruamel.yaml import YAML

    profile, params = Path(profile), Path(params)
    overlay = read_mapping(profile, "params.yaml sections")
    rt = YAML()
    rt.preserve_quotes = True
    rt.width = 4096  # keep params.yaml's long comment lines as they are
    rt.representer.add_representer(type(None), lambda r, _: r.represent_scalar("tag:yaml.org,2002:null", "null"))
    try:
        doc = rt.load(params.read_text())
    except FileNotFoundError:
        raise ParamsError(f"{params}: not found (the pipeline's params.yaml the profile is written into)") from None
    merge(doc, overlay)
    try:
        result = Params.model_validate(_plain(doc))
    except ValidationError as err:
        raise ParamsError(f"{_format_error(profile, err)} (after writing {profile} into {params})") from None
    tmp = params.with_name(params.name + ".tmp")
    with tmp.open("w") as out:
        rt.dump(doc, out)
    tmp.replace(params)
    return result
