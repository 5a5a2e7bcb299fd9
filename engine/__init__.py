"""rubble simulation engine.

The engine builds and runs a LIGGGHTS discrete element (DEM) simulation of a level ice sheet
made of bonded spheres in hexagonal close packing. Parallel bonds (after Potyondy & Cundall)
carry tension, shear, bending and twisting and break when their strength is exceeded, so the
sheet fails in flexure as a sloped, faceted bridge-pier cone is pushed into it. The particles
float in water (gravity, buoyancy and drag). The engine writes the rubble statistics
(z_max, z_min, sum |dz|), broken-bond counts and the force on the cone over time.

Subpackages and modules:
    engine.native  C++ bond model compiled as a LIGGGHTS extension (CMake).
    engine.scene   ice-sheet packing and cone geometry.

The ``rubble`` command line lives above it, in ``cli`` (engine imports nothing above it).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__: str = version("rubble")
except PackageNotFoundError:  # running from a source tree without an installed distribution
    __version__ = "0.1.0"

__all__ = ["__version__"]
