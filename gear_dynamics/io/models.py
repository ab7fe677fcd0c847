"""Load a model file: YAML -> validated ModelSpec -> CompiledModel."""
from __future__ import annotations

import difflib
from pathlib import Path

from gear_dynamics.errors import ConfigError
from gear_dynamics.io.config_loader import load_yaml
from gear_dynamics.model import CompiledModel, ModelSpec, compile_model, parse_model


def models_dir() -> Path:
    """config/models of a source checkout, else of the installed share directory."""
    here = Path(__file__).resolve().parents[2] / "config" / "models"
    if here.is_dir():
        return here
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory("gear_dynamics")) / "config" / "models"
    except (ImportError, LookupError):
        return here


def reference_models() -> list[str]:
    """Names of the reference models shipped in config/models (gear_pair, amt_two_speed, ...)."""
    return sorted(p.stem for p in models_dir().glob("*.yaml"))


def resolve_model_path(name_or_path: str | Path) -> Path:
    """A path as given, or a reference model name (``gear_pair``) in config/models/.

    A name that is neither an existing file nor a reference model is refused with the
    reference names listed (and the closest one suggested).
    """
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists() or len(p.parts) > 1:
        return p
    names = reference_models()
    if str(name_or_path) not in names:
        close = difflib.get_close_matches(str(name_or_path), names, n=1)
        hint = f" (did you mean {close[0]}?)" if close else ""
        raise ConfigError("MODEL", "reference model", str(name_or_path),
                          "a model file (.yaml) or a reference model among: " + ", ".join(names) + hint)
    return models_dir() / f"{name_or_path}.yaml"


def load_model_spec(name_or_path: str | Path) -> ModelSpec:
    path = resolve_model_path(name_or_path)
    return parse_model(load_yaml(path), source=str(path))


def load_model(name_or_path: str | Path) -> CompiledModel:
    return compile_model(load_model_spec(name_or_path))
