"""`python -m mw_lib model --xml OUT.xml`: writes the Go1 with its floor as a standalone MJCF file."""

from __future__ import annotations

from pathlib import Path

import mujoco

from mw_lib.errors import MwError
from mw_lib.go1 import constants as c
from mw_lib.go1.model import build_model

NAME = "model"
HELP = "write the Go1 model (with its floor scene) as a standalone MJCF file"


def add_arguments(parser):
    parser.add_argument("--xml", required=True, type=Path, help="output MJCF path")
    parser.add_argument("--feet-only", action="store_true", help="only the feet touch the floor")
    parser.add_argument("--kp", type=float, default=c.DEFAULT_KP, help="servo stiffness (N m/rad)")
    parser.add_argument("--kd", type=float, default=c.DEFAULT_KD, help="servo damping (N m s/rad)")


def run(args) -> dict:
    xml = build_model(feet_only=args.feet_only, kp=args.kp, kd=args.kd).to_xml_string()
    model = mujoco.MjModel.from_xml_string(xml)  # fail here, not in the user's viewer
    out = Path(args.xml)
    if out.parent and not out.parent.exists():
        raise MwError(f"output folder does not exist: {out.parent}")
    out.write_text(xml)
    return {"xml": str(out), "nq": model.nq, "nu": model.nu, "nsensor": model.nsensor,
            "total_mass_kg": float(model.body_mass.sum()), "feet_only": bool(args.feet_only)}
