"""Scene geometry for rubble: HCP ice sheets, faceted cones and LIGGGHTS data files.

Frame used throughout (metres): ``x`` along the sheet (the cone comes from ``-x`` and moves in
``+x``), ``y`` across it, ``z`` up.

Modules:
    engine.scene.hcp       :func:`hcp_sheet`, :func:`diameter_for_thickness`, :func:`sheet_thickness`.
    engine.scene.cone      :func:`cone_mesh`, :func:`confederation_cone`, :func:`write_stl`.
    engine.scene.datafile  :func:`write_granular_data`, :func:`read_granular_data`, :func:`box_around`.
"""

from engine.scene.cone import cone_mesh, confederation_cone, side_facet_slopes_deg, write_stl
from engine.scene.datafile import box_around, read_granular_data, write_granular_data
from engine.scene.hcp import diameter_for_thickness, hcp_sheet, sheet_thickness

__all__ = [
    "box_around",
    "cone_mesh",
    "confederation_cone",
    "diameter_for_thickness",
    "hcp_sheet",
    "read_granular_data",
    "sheet_thickness",
    "side_facet_slopes_deg",
    "write_granular_data",
    "write_stl",
]
