"""Launch profiles: which nodes a live run starts, with which parameters, and timed actions.

A profile is a YAML file (``config/profiles/NAME.yaml``, or a path)::

    description: rig simulator -> CAN -> the suite, recorded
    duration: 20.0                      # s, default for `gear-dynamics up` (0: until Ctrl-C)
    nodes:                              # started in this order
      - executable: gear_model          # module gear_dynamics.nodes.<executable>
        name: gear_model                # ROS node name (default: the executable)
        params_file: gear_model.yaml    # relative to config/ (optional)
        params: {drive_mode: speed}     # overrides (optional)
        wait: graph                     # graph (default): up once it is in the ROS graph;
                                        # log:TEXT: once its log contains TEXT; none
        barrier: false                  # true: nodes after it start only once it is up (e.g. the
                                        # rig simulator, whose pty the bridge opens); otherwise all
                                        # start together and are waited for afterwards
        enabled: true                   # false: skipped (e.g. live_view)
    actions:                            # service calls at times from the start
      - {at: 12.0, service: /delay_controller/enable, type: std_srvs/srv/SetBool, request: {data: true}}

Parameter values may use ``{run_dir}`` (the run's folder) and ``{domain}`` (ROS_DOMAIN_ID).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from gear_dynamics.errors import ConfigError

CONFIG_DIR = Path(__file__).resolve().parent.parent.parent / "config"


def config_dir() -> Path:
    """config/ of the work tree, else share/gear_dynamics/config of the install."""
    if (CONFIG_DIR / "profiles").is_dir():
        return CONFIG_DIR
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory("gear_dynamics")) / "config"
    except Exception:  # noqa: BLE001 - any lookup failure means: not installed either
        return CONFIG_DIR


@dataclass(frozen=True)
class NodeEntry:
    executable: str
    name: str
    params_file: str = ""
    params: dict = field(default_factory=dict)
    wait: str = "graph"
    enabled: bool = True
    barrier: bool = False


@dataclass(frozen=True)
class Action:
    at: float
    service: str
    type: str
    request: dict


@dataclass(frozen=True)
class LaunchProfile:
    name: str
    source: str
    description: str
    duration: float
    nodes: tuple
    actions: tuple


def profile_path(name_or_path: str) -> Path:
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists():
        return p
    return config_dir() / "profiles" / f"{name_or_path}.yaml"


def available_profiles() -> list[str]:
    return sorted(p.stem for p in (config_dir() / "profiles").glob("*.yaml"))


def load_profile(name_or_path: str) -> LaunchProfile:
    from gear_dynamics.io.config_loader import load_yaml
    path = profile_path(name_or_path)
    if not path.is_file():
        raise ConfigError("--profile", "profile", name_or_path,
                          "a profile name (" + ", ".join(available_profiles()) + ") or a YAML path")
    data = load_yaml(path)
    src = str(path)
    if not isinstance(data, dict):
        raise ConfigError(src, "(top level)", type(data).__name__, "a mapping with nodes, actions, duration")
    unknown = set(data) - {"description", "duration", "nodes", "actions"}
    if unknown:
        raise ConfigError(src, sorted(unknown)[0], data[sorted(unknown)[0]],
                          "one of the keys description, duration, nodes, actions")
    nodes = []
    names = set()
    for i, raw in enumerate(data.get("nodes") or []):
        key = f"nodes[{i}]"
        if not isinstance(raw, dict) or "executable" not in raw:
            raise ConfigError(src, key, raw, "a mapping with an executable")
        extra = set(raw) - {"executable", "name", "params_file", "params", "wait", "enabled", "barrier"}
        if extra:
            raise ConfigError(src, f"{key}.{sorted(extra)[0]}", raw[sorted(extra)[0]],
                              "one of executable, name, params_file, params, wait, enabled, barrier")
        entry = NodeEntry(str(raw["executable"]), str(raw.get("name", raw["executable"])),
                          str(raw.get("params_file", "")), dict(raw.get("params") or {}),
                          str(raw.get("wait", "graph")), bool(raw.get("enabled", True)),
                          bool(raw.get("barrier", False)))
        if not (entry.wait in ("graph", "none") or entry.wait.startswith("log:")):
            raise ConfigError(src, f"{key}.wait", entry.wait, "graph, none or log:TEXT")
        if entry.name in names:
            raise ConfigError(src, f"{key}.name", entry.name, "a node name not used twice")
        names.add(entry.name)
        if entry.params_file and not (config_dir() / entry.params_file).is_file():
            raise ConfigError(src, f"{key}.params_file", entry.params_file, f"a file in {config_dir()}")
        nodes.append(entry)
    if not nodes:
        raise ConfigError(src, "nodes", data.get("nodes"), "at least one node")
    actions = []
    for i, raw in enumerate(data.get("actions") or []):
        key = f"actions[{i}]"
        if not isinstance(raw, dict) or not {"at", "service", "type"} <= set(raw):
            raise ConfigError(src, key, raw, "a mapping with at, service, type (and request)")
        actions.append(Action(float(raw["at"]), str(raw["service"]), str(raw["type"]), dict(raw.get("request") or {})))
    duration = float(data.get("duration", 0.0))
    if duration < 0:
        raise ConfigError(src, "duration", duration, "a time >= 0 s")
    return LaunchProfile(path.stem, src, str(data.get("description", "")), duration, tuple(nodes),
                         tuple(sorted(actions, key=lambda a: a.at)))
