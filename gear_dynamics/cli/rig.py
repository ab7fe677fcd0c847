"""``gear-dynamics rig-sim``: the rig simulator node (nodes/rig_simulator.py) from the command line.

    gear-dynamics rig-sim --profile run_up --end-rpm 12000 --ramp-s 10
    gear-dynamics rig-sim --params-file config/rig_simulator.yaml --pty-link /tmp/rig.pty --no-publish-measured

A thin entry to the same node: every node parameter is a flag (``--name-with-dashes``), given
flags become ``-p name:=value`` ROS arguments, the rest keep their defaults (or the params
file's values). The node runs until Ctrl-C, like ``ros2 run gear_dynamics rig_simulator``.
"""
from __future__ import annotations

import argparse

import yaml


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def register(sub) -> None:
    from gear_dynamics.nodes.rig_simulator import PARAMS
    p = sub.add_parser("rig-sim", help="run the dynamometer simulator on a slcan pty (the rig_simulator node)",
                       description="The rig side of the CAN bus without a rig: drive and brake status frames at "
                                   "the DBC's rates on a pseudo-terminal that can_bridge opens (docs/can.md).")
    p.add_argument("--params-file", help="a ros__parameters YAML file (config/rig_simulator.yaml form)")
    for prm in PARAMS:
        text = prm.description + (f" [{prm.unit}]" if prm.unit else "") + f" (default {prm.default!r})"
        if isinstance(prm.default, bool):
            p.add_argument(_flag(prm.name), dest=prm.name, action=argparse.BooleanOptionalAction, default=None,
                           help=text)
        elif isinstance(prm.default, list):
            p.add_argument(_flag(prm.name), dest=prm.name, type=float, nargs="+", default=None, help=text)
        elif prm.choices:
            p.add_argument(_flag(prm.name), dest=prm.name, choices=prm.choices, default=None, help=text)
        else:
            p.add_argument(_flag(prm.name), dest=prm.name, type=type(prm.default), default=None, help=text)
    p.set_defaults(run=run)


def ros_arguments(args) -> list[str]:
    """``--ros-args`` for the flags given (YAML values, as ``-p name:=value`` takes them)."""
    from gear_dynamics.nodes.rig_simulator import PARAMS
    out = ["--ros-args"]
    if args.params_file:
        out += ["--params-file", args.params_file]
    for prm in PARAMS:
        v = getattr(args, prm.name)
        if v is None:
            continue
        if isinstance(prm.default, float):
            v = float(v)
        text = yaml.safe_dump(v, default_flow_style=True).strip().removesuffix("...").strip()
        out += ["-p", f"{prm.name}:={text}"]
    return out


def run(args) -> int:
    from gear_dynamics.nodes.rig_simulator import main
    return main(["gear-dynamics rig-sim", *ros_arguments(args)])
