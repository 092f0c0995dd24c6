"""Robot model files shipped as package data (see ``README.md`` in this folder).

Drake resolves ``package://drake_models/...`` URLs by downloading the RobotLocomotion models
repository; :func:`use_shipped_models` points a parser's package map at the copy inside this
package instead, so a machine without network access can load the iiwa.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

PACKAGE = "drake_models"
IIWA7_SDF_URL = "package://drake_models/iiwa_description/sdf/iiwa7_with_box_collision.sdf"
"""The iiwa 7 R800 with one box collision geometry per link (the arm of the simulations)."""


def drake_models_path() -> Path:
    """The folder of the shipped ``drake_models`` package (a real directory of this install)."""
    path = Path(str(resources.files(__name__) / PACKAGE))
    if not (path / "iiwa_description" / "sdf").is_dir():
        raise FileNotFoundError(f"the shipped robot models are missing from {path}; reinstall contactplan")
    return path


def use_shipped_models(parser) -> None:
    """Make ``parser`` (a pydrake ``Parser``) resolve ``package://drake_models`` to the shipped
    copy, replacing Drake's downloading entry."""
    package_map = parser.package_map()
    if package_map.Contains(PACKAGE):
        package_map.Remove(PACKAGE)
    package_map.Add(PACKAGE, str(drake_models_path()))
