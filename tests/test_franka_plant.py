"""The Franka plant end to end: pylibfranka (the client a real FR3 uses) against a franky-sim server
on loopback, started by the fixtures (tests/franky_server.py) and always torn down.

What could fail: the shipped FR3 reach ends more than 2 mm from its goal; a log of the run does not
say it was a real robot, or its commands break the FCI's torque or torque-rate limits; resim calls
the sim-to-real gap a failure; the same skill arrives somewhere else in DART; a step of 50 N m
reaches the robot in one cycle instead of at 1000 N m/s; a killed server hangs the run, prints a
traceback, exits 0, or is reported as late as a blocking read would (bench/franka.py measures how
many cycles it takes: the issue's 10).
"""
from __future__ import annotations

import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from franky_server import FrankySim

from motorik.robots import FR3_LIMITS, PlantFault, RobotError, check_stream, load_robot
from motorik.runtime.io.log.mcap_log import read_messages
from motorik.runtime.io.log.metadata import read_metadata

ROOT = Path(__file__).resolve().parents[1]
SKILL = ROOT / "skills" / "reach_fr3.yaml"
GOAL = np.array([0.45, 0.15, 0.35])  # skills/reach_fr3.yaml
# the franky-sim of a loaded 2-core test machine stalls for >8 ms now and then (its loop is Python):
# the arrival tests allow longer silences; the loss test keeps the plant's default (8 cycles)
PATIENT = 200


@pytest.fixture(scope="module")
def franky_run(tmp_path_factory):
    """One run of the shipped reach_fr3 through franky-sim, logged: (summary, log path, robot)."""
    from motorik.runtime.service.run_session import run_skill_file

    log = tmp_path_factory.mktemp("franka") / "reach_fr3.mcap"
    with FrankySim() as sim:
        summary = run_skill_file(str(SKILL), fast=False, log_path=str(log), bus=False, robot_ip=sim.host,
                                 loss_cycles=PATIENT, max_duration=20.0)
    return summary, log, load_robot("fr3")


def logged_states(log, robot_name="fr3"):
    import json

    out = []
    for m in read_messages(str(log), topics=[f"motorik/{robot_name}/state"]):
        out.append(json.loads(m.data))
    return out


def test_the_fr3_reach_through_franky_sim_ends_within_2_mm_of_its_goal(franky_run):
    summary, log, robot = franky_run
    assert summary.done and not summary.fault, summary.lines()
    assert summary.plant.startswith("fr3 at 127.")
    records = logged_states(log)
    q_end = np.asarray(records[-1]["q"])
    error = np.linalg.norm(robot.model.frame_position(q_end, "hand_tcp") - GOAL)
    assert error < 2e-3, f"ended {error * 1e3:.2f} mm from the goal"


def test_a_held_out_reach_through_franky_sim_ends_within_2_mm_of_its_goal():
    """A goal the shipped skill does not name (to the robot's right, higher), same file otherwise."""
    from motorik.runtime.service.run_session import run_skill_file
    from motorik.tasks import loads_skill

    goal = np.array([0.38, -0.22, 0.52])
    source = SKILL.read_text().replace("goal: [0.45, 0.15, 0.35]", f"goal: {goal.tolist()}")
    assert str(goal.tolist()) in source
    skill = loads_skill(source, name="held_out_reach_fr3.yaml")
    with FrankySim() as sim:
        summary = run_skill_file(str(SKILL), skill=skill, fast=False, bus=False, robot_ip=sim.host,
                                 loss_cycles=PATIENT, max_duration=20.0)
    assert summary.done and not summary.fault, summary.lines()
    assert summary.final_errors and max(summary.final_errors.values()) < 2e-3, summary.final_errors


def test_its_log_says_real_robot_and_its_commands_keep_the_fci_limits(franky_run):
    summary, log, robot = franky_run
    meta = read_metadata(str(log))
    assert meta["plant"]["real"] is True and meta["plant"]["kind"] == "FrankaPlant"
    records = logged_states(log)
    t = np.array([r["t"] for r in records])
    q = np.array([r["q"] for r in records])
    qd = np.array([r["qd"] for r in records])
    u = np.array([r["u"] for r in records])
    # the log keeps motorik's torque (gravity included); the robot was sent u - g(q)
    sent = u - np.array([robot.model.gravity(x) for x in q])
    check = check_stream(t, q, qd, sent, FR3_LIMITS, robot.model.joint_names)
    assert check.torque <= 1.0 and check.torque_rate <= 1.0, check.line()
    assert check.velocity <= 1.0 and check.position <= 1.0, check.line()


def test_resim_of_the_real_run_reports_the_sim_to_real_gap_not_a_failure(franky_run):
    _, log, _ = franky_run
    out = subprocess.run([sys.executable, "-m", "motorik.runtime.cli", "replay", str(log), "--resim"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "sim-to-real gap" in out.stdout and "max |dq|" in out.stdout, out.stdout


def test_dart_and_franky_sim_arrive_at_the_same_goal(franky_run):
    """Two physics engines (DART; MuJoCo with joint friction and armature): compare arrival, not samples."""
    from motorik.runtime.loop.tick import Runtime
    from motorik.tasks import load_skill

    summary, log, robot = franky_run
    records = logged_states(log)
    q0 = np.asarray(read_metadata(str(log))["q0"])  # where the robot stood
    rt = Runtime(load_skill(SKILL), robot, q0=q0)
    rt.run(20.0)
    assert rt.skill_done and not rt.fault
    assert summary.label == rt.label == "hold"
    hand_real = robot.model.frame_position(np.asarray(records[-1]["q"]), "hand_tcp")
    hand_dart = robot.model.frame_position(rt.sim.state()[0], "hand_tcp")
    assert np.linalg.norm(hand_real - hand_dart) < 2e-3, (hand_real, hand_dart)


def test_a_torque_step_is_shaped_to_the_torque_rate_limit_not_sent():
    robot = load_robot("fr3")
    with FrankySim() as sim:
        plant = robot.plant(1e-3, address=sim.host, loss_cycles=PATIENT)
        plant.configure()
        plant.activate()
        try:
            received = []
            for k in range(80):
                q, _ = plant.read()
                received.append(np.array(plant.robot_state.tau_J_d))  # what the robot got last cycle
                step = np.zeros(7)
                if k >= 10:
                    step[1] = 50.0  # a 50 N m jump on joint 2: 50 cycles at the 1000 N m/s limit
                mask = plant.step(robot.model.gravity(q) + step)
                if k == 10:
                    assert mask[1] and not mask[0]
        finally:
            plant.deactivate()
    received = np.array(received[1:])
    rate = np.abs(np.diff(received, axis=0)).max(axis=0) / 1e-3
    assert rate[1] <= FR3_LIMITS.dtau_max[1] + 1e-6, rate
    assert rate[1] > 0.9 * FR3_LIMITS.dtau_max[1], rate  # it did ramp, at the limit
    assert received[-1, 1] > 40.0  # and got there after 50 cycles
    assert plant.shaper.shaped >= 45


def killed_run(log):
    """Run reach_fr3 with the plant's default loss threshold, kill the server once the run moves;
    (returncode, stdout, stderr), or None when the run ended before the kill (a franky-sim that
    fell silent for 8 cycles on its own, which an overloaded machine makes happen: a true fault)."""
    with FrankySim() as sim:
        proc = subprocess.Popen([sys.executable, "-m", "motorik.runtime.cli", "run", str(SKILL), "--robot-ip", sim.host,
                                 "--log", str(log), "--no-plot", "--no-bus", "--quiet"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.1)
            if log.exists() and log.stat().st_size > 20_000:  # its first state records are in the log
                break
        time.sleep(0.2)
        if proc.poll() is not None:
            proc.communicate()
            return None
        sim.kill()
        try:
            out, err = proc.communicate(timeout=30.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            pytest.fail("the run hung after the robot was lost")
    return proc.returncode, out, err


def test_a_killed_server_is_a_fault_a_clean_nonzero_exit_and_a_readable_log(tmp_path):
    for attempt in range(5):
        log = tmp_path / f"killed{attempt}.mcap"
        result = killed_run(log)
        if result is not None:
            break
    else:
        pytest.fail("franky-sim fell silent on its own before every kill (machine overloaded)")
    returncode, out, err = result
    assert returncode == 1, (out, err)
    assert "Traceback" not in err and "Traceback" not in out, err
    import json

    events = [json.loads(m.data) for m in read_messages(str(log), topics=["motorik/fr3/events"])]
    faults = [e for e in events if e.get("kind") == "fault"]
    assert len(faults) == 1, faults
    found = re.search(r"no state for (\d+) cycles|closed its connection \((\d+) cycles", faults[0]["message"])
    assert found, faults[0]
    cycles = int(found.group(1) or found.group(2))
    # how fast the loss is seen is bench/franka.py's figure (<= 10 cycles: the target; the
    # plant's threshold is 8 silent cycles); a test only rules out the hang pylibfranka's blocking
    # read made (~1000 cycles): on a loaded machine our own process may sleep through a few cycles
    # while the kernel closes the dead server's socket (23 cycles seen at load 7.5)
    assert cycles <= 200, faults[0]
    assert logged_states(log), "the log has no state records"


def test_an_unreachable_robot_is_one_located_line(tmp_path):
    out = subprocess.run([sys.executable, "-m", "motorik.runtime.cli", "run", str(SKILL), "--robot-ip", "127.77.77.77",
                          "--no-log", "--no-bus", "--quiet"], capture_output=True, text=True, timeout=120)
    assert out.returncode != 0
    assert "Traceback" not in out.stderr
    assert "127.77.77.77" in out.stderr and "cannot connect" in out.stderr, out.stderr


def test_without_pylibfranka_the_message_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "pylibfranka", None)  # as if it were not installed
    plant = load_robot("fr3").plant(1e-3, address="127.0.0.1")
    with pytest.raises(RobotError, match=r"pip install motorik\[franka\]"):
        plant.configure()


def test_a_real_robot_run_refuses_fast_mode_and_an_unconfigured_plant():
    from motorik.runtime.control.errors import RuntimeSetupError
    from motorik.runtime.loop.tick import Runtime
    from motorik.runtime.service.run_session import run_skill_file
    from motorik.tasks import load_skill

    with pytest.raises(RuntimeSetupError, match="real time, paced by the robot"):
        run_skill_file(str(SKILL), fast=True, bus=False, robot_ip="127.0.0.1")
    robot = load_robot("fr3")
    with pytest.raises(PlantFault, match="not configured"):
        Runtime(load_skill(SKILL), robot, plant=robot.plant(1e-3, address="127.0.0.1"))


def test_a_robot_without_a_real_plant_refuses_an_address():
    with pytest.raises(RobotError, match="no real-robot plant"):
        load_robot("panda").plant(1e-3, address="127.0.0.1")
    assert issubclass(PlantFault, RobotError)


def test_the_daemon_serves_the_fr3_through_franky_sim_and_exits_4_when_it_is_lost(tmp_path):
    import json

    from motorik.runtime.io import CommandError, call, endpoint, free_port, open_session
    from test_daemon import wait_answering

    with FrankySim() as sim:
        port = free_port()
        proc = subprocess.Popen([sys.executable, "-m", "motorik.runtime.cli", "daemon", "--robot", "fr3", "--robot-ip",
                                 sim.host, "--robot-loss-cycles", str(PATIENT), "--listen", endpoint(port), "--skills",
                                 str(ROOT / "skills"), "--log-dir", str(tmp_path), "--quiet"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
        session = None
        try:
            first = proc.stdout.readline().strip()
            assert first == f"listening on {endpoint(port)}", (first, proc.stderr.read() if proc.poll() is not None else "")
            session = open_session(connect=endpoint(port))
            wait_answering(session, "fr3", proc)
            call(session, "fr3", "load", {"path": "reach_fr3.yaml"}, timeout=60.0)
            status = call(session, "fr3", "start", timeout=30.0)
            log = status["log"]
            deadline = time.monotonic() + 60
            while status["state"] != "done" and time.monotonic() < deadline:
                time.sleep(0.2)
                status = call(session, "fr3", "status", timeout=30.0)  # a loaded machine answers late
            assert status["state"] == "done", status
            meta = read_metadata(log)
            assert meta["plant"]["real"] is True
            q_end = np.asarray(logged_states(log)[-1]["q"])
            error = np.linalg.norm(load_robot("fr3").model.frame_position(q_end, "hand_tcp") - GOAL)
            assert error < 2e-3, f"ended {error * 1e3:.2f} mm from the goal"
            sim.kill()
            try:
                _, err = proc.communicate(timeout=30.0)
            except subprocess.TimeoutExpired:
                pytest.fail("the daemon hung after its robot was lost")
            assert proc.returncode == 4, err
            assert "Traceback" not in err and "its robot is lost: plant fault" in err, err
            del json
        finally:
            if session is not None:
                session.close()
            if proc.poll() is None:
                proc.kill()
                proc.wait()


def test_an_interrupted_run_lets_the_robot_go_and_the_next_run_drives_it(tmp_path):
    """SIGINT mid-run: exit 0, the log complete, and the next run connects and drives the robot.
    (The process's exit releases the robot too; that a plant kept alive must be deactivated is
    the next test's: the robot does not answer a second client while the first controls it.)"""
    import signal as signals

    from motorik.runtime.io.log.mcap_log import is_complete
    from motorik.runtime.service.run_session import run_skill_file

    log = tmp_path / "interrupted.mcap"
    with FrankySim() as sim:
        proc = subprocess.Popen([sys.executable, "-m", "motorik.runtime.cli", "run", str(SKILL), "--robot-ip", sim.host,
                                 "--log", str(log), "--no-plot", "--no-bus", "--quiet", "--robot-loss-cycles",
                                 str(PATIENT)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.1)
            if log.exists() and log.stat().st_size > 20_000:
                break
        proc.send_signal(signals.SIGINT)
        out, err = proc.communicate(timeout=30.0)
        assert proc.returncode == 0, (out, err)
        assert is_complete(str(log))
        again = run_skill_file(str(SKILL), fast=False, bus=False, robot_ip=sim.host, loss_cycles=PATIENT,
                               duration=0.5)
    assert again.ticks >= 490 and not again.fault, again.lines()


def test_a_robot_held_by_another_controller_is_a_fault_in_seconds_not_a_hang():
    """franky-sim never answers a second client while a first one controls it; pylibfranka's Robot()
    would wait for good, holding the GIL. The plant tries the handshake in a child process first."""
    from motorik.robots import franka_plant

    robot = load_robot("fr3")
    with FrankySim() as sim:
        first = robot.plant(1e-3, address=sim.host, loss_cycles=PATIENT)
        first.configure()
        first.activate()
        for _ in range(20):
            q, _ = first.read()
            first.step(robot.model.gravity(q))
        t0 = time.monotonic()
        with pytest.raises(PlantFault, match="did not answer libfranka's handshake"):
            robot.plant(1e-3, address=sim.host).configure()
        assert time.monotonic() - t0 < franka_plant.HANDSHAKE_TIMEOUT + 10.0
        first.deactivate()


def test_ending_on_a_dead_connection_reports_what_failed_and_never_raises():
    """deactivate is the safe end whatever the connection's state: it does not raise, and what
    failed on the way (the robot gone before it was told to stop) comes back to be reported."""
    robot = load_robot("fr3")
    with FrankySim() as sim:
        plant = robot.plant(1e-3, address=sim.host, loss_cycles=PATIENT)
        plant.configure()
        plant.activate()
        for _ in range(20):
            q, _ = plant.read()
            plant.step(robot.model.gravity(q))
        sim.kill()  # the plant has not read since: it does not know yet
        time.sleep(0.2)
        problems = plant.deactivate()
    assert problems and all(p.startswith(f"robot {sim.host}: ") for p in problems), problems
    assert plant.deactivate() == []  # ending twice is nothing
    assert robot.plant(1e-3, address=sim.host).deactivate() == []  # never configured: nothing to end
