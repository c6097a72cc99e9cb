"""The grammar of module assemblies: catalogs, productions, assemblies, checks and URDF.

Knows nothing of the search, the solver or the viewer: it turns catalog data and a sequence of
choices into a robot, and says whether that robot's parts overlap.
"""

from ._assembly import Assembly, derive
from ._catalog import (
    CATALOG_DIR,
    Attachment,
    BaseMount,
    Box,
    Catalog,
    Connection,
    Inertial,
    JointSpec,
    Module,
    Pose,
)
from ._catalog_load import catalog_from_dict, load_catalog, resolve_catalog_path
from ._catalog_summary import catalog_summary
from ._limits import MAX_CONNECTIONS, MAX_JOINTS
from ._chain import GRAVITY, ChainBody, ChainJoint, SerialChain
from ._document import AssemblyDocument, read_document
from ._errors import CatalogError, DerivationError, GrammarError
from ._grammar import END, START, Derivation, End, Grammar
from ._instructions import assembly_instructions
from ._overlap import Overlap, OverlapReport
from ._posture import AT_BASE, SURFACE, Environment, Obstacle, PostureCheck, base_underside, check_overlaps
from ._distance import corners as box_corners
from ._spatial import is_proper_rotation, joint_kind, rotation_from_rpy
from ._toml import Table, load_toml
from ._urdf import expand_xacro, urdf_string, xacro_document
from ._xacro_macros import VELOCITY_LIMIT

__all__ = [
    "AssemblyDocument",
    "Table",
    "load_toml",
    "read_document",
    "box_corners",
    "is_proper_rotation",
    "joint_kind",
    "rotation_from_rpy",
    "CATALOG_DIR",
    "END",
    "GRAVITY",
    "START",
    "VELOCITY_LIMIT",
    "Assembly",
    "Attachment",
    "BaseMount",
    "Box",
    "Catalog",
    "CatalogError",
    "ChainBody",
    "ChainJoint",
    "Connection",
    "Derivation",
    "DerivationError",
    "End",
    "Grammar",
    "GrammarError",
    "Inertial",
    "JointSpec",
    "Module",
    "Overlap",
    "OverlapReport",
    "Pose",
    "SerialChain",
    "assembly_instructions",
    "check_overlaps",
    "AT_BASE",
    "SURFACE",
    "Environment",
    "Obstacle",
    "PostureCheck",
    "base_underside",
    "derive",
    "expand_xacro",
    "load_catalog",
    "catalog_from_dict",
    "catalog_summary",
    "MAX_CONNECTIONS",
    "MAX_JOINTS",
    "resolve_catalog_path",
    "urdf_string",
    "xacro_document",
]
