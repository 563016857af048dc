"""Hard limits on what one skill may cost to read, check and run.

A skill can arrive from the wire (``cmd/load {"yaml"}``), so every stage that could grow
out of proportion to the text has a limit, and a skill over a limit is refused with a
located error that names the limit (``limit tasks.input_limits.YAML_NODES = 100000``). The
values are far above anything a real skill needs (the example skills use < 1 % of each)
and low enough that a skill within all of them loads in well under a second.

==================  =========  =================================================================
limit               value      what it bounds
==================  =========  =================================================================
SKILL_CHARS         1 Mi       characters of skill text (a YAML file or ``load {"yaml"}``)
YAML_NODES          100 000    YAML nodes after expanding aliases (billion laughs)
YAML_ALIASES        1 000      ``*alias`` references in one file
DESCRIPTION_CHARS   16 Ki      characters of ``description:``
EXPR_NODES          5 000      syntax-tree nodes of one expression after inlining ``done('p')``
SKILL_EXPR_NODES    100 000    syntax-tree nodes visited compiling all expressions of a skill
N_BASIS             5 000      basis functions of one primitive
PRIMITIVE_PARAMS    200 000    forcing weights (n_dims x n_basis) summed over all primitives
PETRI_MARKINGS      20 000     markings the Petri net analysis explores
PETRI_FIRINGS       2 000 000  transition-enabling tests + ancestor comparisons in that analysis
MESH_BYTES          64 Mi      bytes of one mesh file a scene names (a 1 GB sparse .stl cost check 5 s, 1.25 GB)
SCENE_OBJECTS       64         objects plus sensors of one scene (each is a DART body the daemon builds and collides)
SCENE_MESH_BYTES    64 Mi      bytes of all mesh files of one scene together
==================  =========  =================================================================

Petri nets over ``PETRI_MARKINGS`` are not refused: the analysis reports that it stopped
and checks only the part it explored (no deadlock is reported from the unexplored frontier).
"""
from __future__ import annotations

__all__ = ["SKILL_CHARS", "YAML_NODES", "YAML_ALIASES", "DESCRIPTION_CHARS", "EXPR_NODES", "SKILL_EXPR_NODES",
           "N_BASIS", "PRIMITIVE_PARAMS", "PETRI_MARKINGS", "PETRI_FIRINGS", "MESH_BYTES", "SCENE_OBJECTS",
           "SCENE_MESH_BYTES", "named"]

SKILL_CHARS = 1 << 20
YAML_NODES = 100_000
YAML_ALIASES = 1_000
DESCRIPTION_CHARS = 16 << 10
EXPR_NODES = 5_000
SKILL_EXPR_NODES = 100_000
N_BASIS = 5_000
PRIMITIVE_PARAMS = 200_000
PETRI_MARKINGS = 20_000
PETRI_FIRINGS = 2_000_000
MESH_BYTES = 64 << 20
SCENE_OBJECTS = 64
SCENE_MESH_BYTES = 64 << 20


def named(name: str) -> str:
    """``"limit tasks.input_limits.NAME = value"``: how an error message names the limit it hit."""
    return f"limit tasks.input_limits.{name} = {globals()[name]}"
