"""A gear-train model as data: bodies, couplings, bearings, meshes, loads, drives, feedback.

``parse_model(mapping, source)`` validates a configuration mapping (read from
YAML by ``gear_dynamics.io``) and returns a ``ModelSpec``; ``compile_model``
(compiled.py) turns that into flat arrays for the numba kernels.

- ``types``: the data types (frozen dataclasses) and the kinds as str enums;
- ``parsing``: the YAML mapping -> ModelSpec, with one-line errors;
- ``mesh_lines``: the mesh-line physics (the lines a spur/helical/hypoid pair implies, damping);
- ``tooth_faults``: a fault on one tooth of a mesh's gear (``meshes[].faults``).
"""
from gear_dynamics.model.spec.parsing import MESH_KEYS, MIN_STEPS_PER_MESH_PERIOD, parse_model
from gear_dynamics.model.spec.types import (
    AXES,
    COUPLINGS,
    LOAD_TYPES,
    MESH_TYPES,
    UNITS,
    Axis,
    Coupling,
    Dof,
    Drive,
    DriveMode,
    DteForm,
    FaultType,
    Feedback,
    Load,
    LoadType,
    Mesh,
    MeshCoupling,
    MeshLine,
    MeshType,
    ModelSpec,
    RollingBearing,
    SolverMethod,
    Term,
    ToothFault,
    Units,
)

__all__ = ["AXES", "COUPLINGS", "LOAD_TYPES", "MESH_KEYS", "MESH_TYPES", "MIN_STEPS_PER_MESH_PERIOD", "UNITS",
           "Axis", "Coupling", "Dof", "Drive", "DriveMode", "DteForm", "FaultType", "Feedback", "Load", "LoadType",
           "Mesh", "MeshCoupling", "MeshLine", "MeshType", "ModelSpec", "RollingBearing", "SolverMethod", "Term",
           "ToothFault", "Units", "parse_model"]
