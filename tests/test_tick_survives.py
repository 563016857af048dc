"""The tick survives whatever a skill carries (issue 24, item 1).

A hot swap of a skill with ``duration: 1.0e+300`` raised OverflowError inside the tick
(``_swap_in`` -> ``CompiledSkill`` -> ``spring._augmented``), outside its fault handling,
and the daemon exited. Now: a finite but absurd value is refused at load naming its bound;
the compiled core is built before the tick (`Runtime.prepare`), and whatever still fails at
the tick boundary is a fault and the safe hold.
"""
import numpy as np
import pytest

from motorik.errors import MotorikError
from motorik.primitives import DiscreteDMP
from motorik.runtime.loop.tick import SAFE_HOLD, Runtime, RuntimeConfig, RuntimeSetupError
from motorik.runtime.service.skill_set import apply_set
from motorik.tasks import loads_skill
from motorik.tasks.errors import SkillError

from test_runtime import TWO_STEP

ABSURD = """
skill: x
robot: panda
primitives:
  p:
    joints: [0]
    discrete: {goal: [0.1], duration: DURATION}
    gains: {kp: KP}
    priority: PRIORITY
    weight: WEIGHT
automaton:
  modes:
    m: {active: [p], final: true}
"""


def absurd(duration="1.0", kp="100", priority="0", weight="1"):
    return (ABSURD.replace("DURATION", duration).replace("KP", kp).replace("PRIORITY", priority)
            .replace("WEIGHT", weight))


@pytest.mark.parametrize("fields, bound, line", [
    ({"duration": "1.0e+300"}, "DURATION_MAX", 7),
    ({"duration": "1.0e-300"}, "DURATION_MIN", 7),
    ({"duration": "1.0e12"}, "DURATION_MAX", 7),  # no sign after e: a number (YAML 1.2), not a string
    ({"kp": "1e300"}, "GAIN_MAX", 8),
    ({"priority": "1" + "0" * 30}, "PRIORITY_MAX", 9),
    ({"weight": "1e-300"}, "WEIGHT_MIN", 10),
])
def test_absurd_values_are_refused_at_load_naming_their_bound(fields, bound, line):
    with pytest.raises(SkillError) as info:
        loads_skill(absurd(**fields), "<x>")
    msg = str(info.value)
    assert bound in msg and f"<x>:{line}:" in msg, msg


def test_a_rhythmic_period_and_a_duration_override_have_the_same_bound():
    text = absurd().replace("discrete: {goal: [0.1], duration: 1.0}", "rhythmic: {period: 1.0e300, shape: sine, amplitude: 0.1}")
    with pytest.raises(SkillError, match=r"<x>:7:.*'period' must be a duration in \[0.001, 1e\+06\] s.*DURATION_MAX"):
        loads_skill(text, "<x>")
    with pytest.raises(MotorikError, match="DURATION_MAX"):
        DiscreteDMP(1, 5, tau=1e300)
    dmp = DiscreteDMP(1, 5, tau=0.5)
    with pytest.raises(MotorikError, match="DURATION_MIN"):
        dmp.tau = 1e-300
    assert dmp.tau == 0.5


def test_set_tau_to_an_absurd_value_is_refused_and_changes_nothing():
    skill = loads_skill(absurd(), "<x>")
    for value in (1e300, 1e-300):
        with pytest.raises(MotorikError, match="DURATION_M"):
            apply_set(skill, {"primitive": "p", "param": "tau", "value": value})
    assert skill.primitives["p"].dmp.tau == 1.0


@pytest.fixture(scope="module")
def panda():
    from motorik.robots import load_robot

    return load_robot("panda")


def _running(panda, core="auto"):
    rt = Runtime(loads_skill(TWO_STEP), panda, config=RuntimeConfig(core=core))
    for _ in range(20):
        rt.tick()
    return rt


def _bypassing_the_checks(tau):
    """A skill whose DMP holds `tau` although the loader would refuse it (as a skill built by
    hand in Python, or a value that got past every check, would)."""
    skill = loads_skill(TWO_STEP.replace("two_step", "x"))
    skill.primitives["first"].dmp._tau = tau
    return skill


@pytest.mark.parametrize("tau", [1e300, 1e-300])
def test_a_swap_the_compiled_core_cannot_take_is_refused_before_the_tick(panda, tau):
    rt = _running(panda)
    assert rt.compiled
    with pytest.raises(RuntimeSetupError, match="compiled core cannot take"):
        rt.swap(_bypassing_the_checks(tau))
    r = rt.tick()  # the running skill goes on untouched
    assert r.label == "first" and not r.fault


def test_a_swap_that_fails_at_the_tick_boundary_is_a_fault_and_a_hold(panda):
    rt = _running(panda)
    skill = loads_skill(TWO_STEP.replace("two_step", "x"))
    prepared = rt.prepare(skill)

    def broken():
        raise OverflowError("(34, 'Numerical result out of range')")

    prepared.begin = broken  # what the graph's start would raise
    rt.swap(skill, prepared=prepared)
    r = rt.tick()  # raised out of the tick before
    assert r.label == SAFE_HOLD or "holding" in r.label or r.fault
    assert "could not start" in r.fault and "OverflowError" in r.fault
    for _ in range(50):
        r = rt.tick()
    assert r.fault and np.isfinite(r.u).all() and (np.abs(r.u) <= panda.model.tau_max + 1e-9).all()


def test_an_absurd_tau_inside_the_tick_is_a_fault_and_a_hold(panda):
    """The reference path computes the step matrix in the tick: a tau that got past the checks
    (a reset sets the DMP's tau at a transition) faults there, and the loop goes on holding."""
    rt = Runtime(_bypassing_the_checks(1.0), panda, config=RuntimeConfig(core="reference"))
    rt.tick()
    rt._active.bound["first"].dmp._tau = 1e300  # as a reset would set it, without the setter's check
    for _ in range(5):
        r = rt.tick()
    assert r.fault and r.label == SAFE_HOLD, (r.fault, r.label)
    assert np.isfinite(r.u).all()
