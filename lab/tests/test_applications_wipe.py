"""skills/wipe_table.yaml: the sponge presses 10 N within 10 % RMS while it wipes circles."""
import numpy as np

from lab.applications.wipe_study import SKILL, run_wipe, save
from motorik.tasks import check


def test_wipe_table_checks_clean():
    errors = [p for p in check(SKILL) if p.severity == "error"]
    assert not errors, errors


def test_wiping_holds_the_normal_force_and_the_path(tmp_path):
    """A shortened wipe (2.5 s, one circle and a quarter after a 0.5 s settle): the table's
    normal force on the sponge stays within 10 % RMS of the 10 N command (the issue's target;
    the full study gives ~1.5 %), the hand follows the primitive's circle within 5 mm RMS in
    the table's plane, and it really wipes (the path spans the 12 cm circle)."""
    r = run_wipe(SKILL, wipe_time=2.5)
    assert not r.fault
    assert r.force_rms_relative < 0.10
    assert abs(r.force_true.mean() - 10.0) < 0.2
    assert r.path_rms < 5e-3
    span = r.hand[:, :2].max(axis=0) - r.hand[:, :2].min(axis=0)
    assert np.all(span > 0.09)
    files = save(r, str(tmp_path), "test")
    assert all((tmp_path / f.split("/")[-1]).stat().st_size > 0 for f in files)
