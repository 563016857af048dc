"""The shared state of one skill build: the expression environment, the problem list, where files are.

`loader.build_skill` creates one `BuildContext` per load; `PrimitiveBuilder` and
`GraphBuilder` read and extend it (known primitive kinds, primitives that failed to build
so that their uses do not cascade into more errors).
"""
from __future__ import annotations

from .criteria import criteria_text
from .errors import Loc, Problems, SkillError
from .expr import Env, Expr, compile_ast, compile_expr, expr_loc
from .paths import UNCONFINED, SkillPaths
from .yamlsrc import Y

__all__ = ["BuildContext", "names_of", "always_true"]


class BuildContext:
    """The meaning stage's shared state: one instance per load (environment, problems, base directory,
    and `paths`, the resolver every file the skill names goes through)."""

    def __init__(self, env: Env, P: Problems, file: str, base_dir: str, paths: SkillPaths = UNCONFINED):
        self.env, self.P, self.file, self.base_dir = env, P, file, base_dir
        self.paths = paths
        self.kinds: dict[str, str] = {}  # primitive -> "discrete" | "rhythmic"
        self.failed: dict[str, Loc] = {}  # primitives reported broken (where): their uses are not errors again

    # -- expressions ---------------------------------------------------------------------
    def expr(self, node: Y, want: str = "bool", context: str = "guard", vec_len: int | None = None) -> Expr | None:
        try:
            return compile_expr(node.v, expr_loc(node.loc, node.quoted), self.env, want, context, vec_len)
        except SkillError as exc:
            self.P.add(exc)
            return None

    def crit(self, node: Y, self_prim: str | None, context: str) -> Expr | None:
        if isinstance(node.v, (str, bool)) or (isinstance(node.v, (int, float)) and not isinstance(node.v, bool)):
            return self.expr(node, "bool", context)
        leaves: list = []
        try:
            text = criteria_text(node, self_prim, leaves, self.env.spaces)
            for leaf, loc, quoted in leaves:  # locate errors at the leaf that has them
                compile_ast(leaf, expr_loc(loc, quoted), self.env, context)
            return compile_expr(text, node.loc, self.env, "bool", context)
        except SkillError as exc:
            self.P.add(exc)
            return None



def names_of(node: Y) -> list[tuple[str, Loc]]:
    """A name or a list of names with their locations."""
    if isinstance(node.v, str):
        return [(node.v, node.loc)]
    return [(i.v, i.loc) for i in node.v]


def always_true(env: Env, loc: Loc) -> Expr:
    """The guard of an edge/transition without ``when:``."""
    return compile_expr(True, loc, env, "bool", "guard")
