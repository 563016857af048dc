"""motorik.tasks: the discrete layer of a skill.

Hybrid automata and Petri nets whose modes/places hold motor primitives, a guard/reset
expression language, the YAML skill format (FORMAT.md) and a Python builder, and `check`.
Imports only `motorik.primitives`, networkx and pyyaml: a task graph is stepped with a
plain `Snapshot` and answers a `Step`.
"""
from .check import check
from .automaton import Edge, HybridAutomaton, Mode
from .builder import SkillBuilder
from .errors import InvariantViolation, Loc, Problem, SkillError
from .expr import Expr
from .learned import learned_skill_source, relocated_skill_source
from .loader import load_skill, loads_skill
from .petri import PetriNet, Place, Transition
from .render import to_dot, to_mermaid, to_networkx
from .sequence import replay_kinematic, sequential_skill
from .skill import Skill
from .snapshot import Snapshot, Step
from .spec import FrameSpace, Gains, JointSpace, PrimitiveSpec

__all__ = [
    "replay_kinematic", "sequential_skill",
    "check", "learned_skill_source", "relocated_skill_source", "load_skill", "loads_skill", "Skill", "SkillBuilder", "SkillError", "InvariantViolation",
    "HybridAutomaton", "PetriNet", "Snapshot", "Step", "PrimitiveSpec", "JointSpace", "FrameSpace",
    "Gains", "Mode", "Edge", "Place", "Transition", "Expr", "Loc", "Problem", "to_dot", "to_mermaid", "to_networkx",
]
