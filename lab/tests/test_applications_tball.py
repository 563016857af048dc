"""skills/tball.yaml: the imitation of the teacher grazes the ball; a few learning updates hit it far."""
import numpy as np
import pytest

from lab.applications.tball import SKILL, SWING_JOINTS, imitation, learn_tball, teacher_swing
from motorik.runtime.learning.world_episodes import WorldRollout, weights_source
from motorik.tasks import load_skill, loads_skill


def test_the_skill_holds_the_imitation_of_the_teacher():
    """The swing weights in the file are the DMP fitted to the teacher's demonstration (to the
    6 digits written), and the DMP reproduces the demonstration within 0.03 rad (5 basis functions)."""
    skill = load_skill(SKILL)
    dmp = imitation()
    np.testing.assert_allclose(skill.primitives["swing"].dmp.theta, dmp.theta, atol=1e-6)
    t, q = teacher_swing()
    ro = dmp.rollout(dt=1e-3, duration=t[-1])
    y = np.asarray(ro.y)[: len(q)]
    assert np.abs(y - q[: len(y), list(SWING_JOINTS)]).max() < 0.03


@pytest.fixture(scope="module")
def rollout():
    return WorldRollout(SKILL)


def test_imitation_alone_hits_weakly(rollout):
    """Run as is, the bat passes ~5 cm above the ball's centre: the ball leaves the tee but
    flies less than 0.6 m (a square hit at the same speed flies ~0.9 m)."""
    r = rollout.run(rollout.theta0)
    assert not r.fault and r.terms["landed"]
    assert 0.1 < r.terms["distance"] < 0.6


def test_a_few_updates_of_power_hit_much_farther():
    """One PoWER update of 10 rollouts (seed 0, deterministic) already sends the ball more than
    1.5x as far as the imitation (the study's 500 rollouts: see lab/applications/tball.py)."""
    curve, theta, ro = learn_tball("power", 0, rollouts=10, batch=10)
    assert curve[-1][1] > 1.5 * curve[0][1]
    # the learned weights go back into the file and load as they were learned
    k = len(ro.param_names)
    text = weights_source(ro.source, {"swing": theta[k:]}, ro.file)
    sk = loads_skill(text, name=ro.file)
    np.testing.assert_array_equal(sk.primitives["swing"].dmp.theta, theta[k:])


def test_world_episodes_refuse_what_a_learner_should_not_send(rollout):
    """The same checks as the skill episodes (one face, `RolloutEpisodes`): shape and finiteness."""
    from motorik.runtime.learning.world_episodes import WorldEpisodes, WorldEpisodesError

    with WorldEpisodes(rollout) as ep:
        with pytest.raises(WorldEpisodesError, match=rf"thetas: expected shape \(B, {ep.n_params}\).*of skill 'tball'"):
            ep.evaluate(np.zeros((1, ep.n_params + 1)))
        bad = np.tile(ep.theta0, (1, 1))
        bad[0, 0] = np.nan
        with pytest.raises(WorldEpisodesError, match="finite"):
            ep.evaluate(bad)
