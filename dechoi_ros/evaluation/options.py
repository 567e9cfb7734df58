"""Reading a dataclass's options from YAML plus command-line overrides, with one-line errors."""
from __future__ import annotations

from dataclasses import fields
from pathlib import Path
from typing import Any

from dechoi_ros.errors import DechoiError


def load_options(cls: type, path: str | Path | None, overrides: dict[str, Any], what: str) -> dict[str, Any]:
    """The options for ``cls``: the YAML mapping at ``path`` (if any) updated by the non-None ``overrides``.

    ``what`` names the config in messages ("evaluation", "evaluator training").
    """
    data: dict[str, Any] = {}
    if path is not None:
        import yaml

        path = Path(path)
        if not path.is_file():
            raise DechoiError(f"{what} config {path} does not exist")
        data = yaml.safe_load(path.read_text()) or {}
        if not isinstance(data, dict):
            raise DechoiError(f"{path}: expected a mapping of options")
    data.update({k: v for k, v in overrides.items() if v is not None})
    unknown = sorted(set(data) - {f.name for f in fields(cls)})
    if unknown:
        raise DechoiError(f"{path}: unknown {what} option(s) {', '.join(unknown)}")
    return data
