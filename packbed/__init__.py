"""packbed: sequential gravitational deposition of spheres with adhesion.

Implements the model of Dyachenko & Dyachenko, Theor. Found. Chem. Eng. 50 (2016): spheres fall one
at a time into a container, stick to a contact with an adhesion test, otherwise roll to a stable
three-point position; the porosity profile near the walls is then measured. Importing the package
has no side effects (no MPI initialisation, no JIT compilation).
"""

__version__ = "0.3.0.dev0"
