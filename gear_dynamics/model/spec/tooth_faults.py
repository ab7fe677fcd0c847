"""Tooth faults as model data: ``meshes[].faults``, one entry per faulty tooth.

A fault sits on one tooth of one gear of a mesh (``gear``: the pinion's or the gear's body
name) and acts once per revolution of that gear, over the tooth's contact window::

    faults:
      - name: cracked_tooth
        gear: pinion           # body name of the pinion or the gear of this mesh
        tooth: 3               # 0 .. teeth - 1
        type: stiffness_loss   # the mesh stiffness loses `loss` while the tooth is in contact
        loss: 0.10             # fraction in [0, 1)
        window: {start: 0.0, length: 1.0}   # mesh periods after the tooth's entry (defaults)

Tooth numbering: tooth j of a gear with Z teeth enters contact when its tooth phase
``u = Z q + phase0`` (q the gear's spin angle, phase0 the mesh's ``phase.offset_rad``)
reaches ``2 pi j`` modulo ``2 pi Z``. Under rigid rolling (``Z_p q_p = Z_g q_g``) u is the
mesh phase, so tooth j of either gear enters at the start of mesh period j (mod Z), and for a
geometry stiffness (``mesh_stiffness_geometry``: phase 0 = a pair enters at point A) the
window ``start: 0, length: eps_alpha`` is exactly the tooth's path of contact.

``stiffness_loss`` is the plain form for a Fourier-described mesh, which does not know its
pairs: the whole mesh stiffness is scaled by ``1 - loss`` over the window (Chaari, Fakhfakh &
Haddar 2009 and most lumped-model fault studies model a tooth crack by such a stiffness
reduction over the cracked tooth's meshing period). Within the single-pair zone it is the
loss of that tooth's pair stiffness; the default window (one mesh period) is where the
tooth carries the load as the newest pair.
"""
from __future__ import annotations

from gear_dynamics.errors import ModelError
from gear_dynamics.model.fields import Section
from gear_dynamics.model.spec.types import FaultType, Mesh, ToothFault

FAULT_KEYS = {"name", "gear", "tooth", "type", "loss", "window"}


def parse_tooth_faults(sec: Section, gears: dict) -> tuple[ToothFault, ...]:
    """The ``faults`` list of a mesh section; ``gears`` maps body name -> (spin DOF, teeth)."""
    if not sec.has("faults"):
        return ()
    faults = tuple(_parse_fault(f, gears) for f in sec.sections("faults"))
    names = [f.name for f in faults]
    if len(set(names)) != len(names):
        raise sec.error("faults", names, "distinct fault names")
    return faults


def _parse_fault(sec: Section, gears: dict) -> ToothFault:
    sec.reject_unknown(FAULT_KEYS)
    gear = sec.string("gear", choices=list(gears))
    dof, teeth = gears[gear]
    ftype = sec.choice("type", FaultType, FaultType.STIFFNESS_LOSS)
    start, length = 0.0, 1.0
    if sec.has("window"):
        win = sec.section("window")
        win.reject_unknown({"start", "length"})
        start = win.number("start", 0.0)
        length = win.number("length", 1.0, min=0, min_exclusive=True, max=float(teeth))
    return ToothFault(name=sec.string("name"), gear=gear, dof=dof, teeth=teeth,
                      tooth=sec.integer("tooth", min=0, max=teeth - 1), type=ftype,
                      severity=sec.number("loss", min=0, max=0.99), window_start=start, window_length=length)


def stiffness_loss_fault(mesh: Mesh, name: str, gear: str, tooth: int, loss: float,
                         window_start: float = 0.0, window_length: float = 1.0) -> ToothFault:
    """A stiffness_loss fault on ``tooth`` of ``gear`` (the body name of ``mesh``'s pinion or gear,
    or "pinion" / "gear"), for callers that build faults in code (the rig simulator, the bench)."""
    gears = {mesh.pinion: (mesh.pinion_dof, mesh.teeth_pinion), mesh.gear: (mesh.gear_dof, mesh.teeth_gear)}
    body = {"pinion": mesh.pinion, "gear": mesh.gear}.get(gear, gear)
    if mesh.pinion_dof is None or body not in gears:
        raise ModelError(f"tooth fault {name!r}: no gear {gear!r} on mesh {mesh.name!r}; gears: "
                         f"{[mesh.pinion, mesh.gear] if mesh.pinion_dof else 'none (a generic mesh)'}")
    dof, teeth = gears[body]
    if not 0 <= tooth < teeth:
        raise ModelError(f"tooth fault {name!r}: tooth {tooth}: expected 0 .. {teeth - 1} ({body} has {teeth} teeth)")
    if not 0.0 <= loss < 1.0:
        raise ModelError(f"tooth fault {name!r}: loss {loss!r}: expected a fraction in [0, 1)")
    return ToothFault(name=name, gear=body, dof=dof, teeth=teeth, tooth=int(tooth), type=FaultType.STIFFNESS_LOSS,
                      severity=float(loss), window_start=float(window_start), window_length=float(window_length))
