"""What contact costs: the DART step of the T-ball world against the robot alone, same run.

Four worlds, each stepped with the same computed-torque swing (joint 1 sweeps from -1.2 to
+1.2 rad in 1 s through the ball, the other joints hold the swing posture of
`skills/tball.yaml`; the torque is computed outside the timed region):

* ``empty``  - the Panda alone (``robot.simulation``), the floor every world pays;
* ``tball-tools`` - the T-ball scene (ground, tee, ball, bat on the hand) as it was before
  issue 24: only the attached tools collide (``robot_collision=False``);
* ``tball``  - the T-ball scene as a skill now gets it: the robot's links collide too (their
  URDF collision meshes and boxes): contact detection on every step (the ball rests on its
  tee, then is hit and flies), the contact readout (`ContactReader.update`) included;
* ``tball+read`` - the same plus what a tick reads of the world (object states of all
  objects and the net contact wrench on the ball).

A second table gives the floor of a world skill's tick, what no implementation of the tick
can avoid: ``pin.computeAllTerms`` on the controller's model plus the raw ``world.step()``
(no readout), for the robot alone, the old T-ball world and the new one.

Blocks of the worlds alternate so that machine load hits all alike. Prints medians with
p10/p90 per step, the ratio to ``empty`` (target: ``tball`` <= 2x) and of the new world to
the old one, and where the ball went.

Usage: OPENBLAS_NUM_THREADS=1 python bench/contact.py [--reps 7] [--steps 1500]
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
SKILL = os.path.join(HERE, "..", "skills", "tball.yaml")
POSTURE = np.array([0.0, 0.4, 0.0, -1.4, 0.0, 3.37, 0.785])


def _swing(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Desired (q, qd, qdd) of the swing at time t [s]: minimum-jerk q1 from -1.2 to 1.2 rad in 1 s."""
    T, a, b = 1.0, -1.2, 1.2
    s = min(max(t / T, 0.0), 1.0)
    q = POSTURE.copy()
    qd = np.zeros(7)
    qdd = np.zeros(7)
    q[0] = a + (b - a) * (10 * s**3 - 15 * s**4 + 6 * s**5)
    qd[0] = (b - a) / T * (30 * s**2 - 60 * s**3 + 30 * s**4)
    qdd[0] = (b - a) / T**2 * (60 * s - 180 * s**2 + 120 * s**3)
    return q, qd, qdd


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=7, help="alternating blocks per world")
    ap.add_argument("--steps", type=int, default=1500, help="steps per block (1 ms each: the swing and the flight)")
    args = ap.parse_args(argv)

    import dartpy
    import pinocchio

    from motorik.robots import load_robot
    from motorik.runtime.control.scene_binding import build_world, robot_scene

    from motorik.tasks import load_skill

    robot = load_robot("panda")
    skill = load_skill(SKILL)
    objects, _ = robot_scene(skill.scene)
    model = robot.tool_model(objects)  # the controller knows the bat
    start = _swing(0.0)[0]

    def fresh(kind):
        if kind == "empty":
            sim = robot.simulation(1e-3)
        elif kind == "tools":
            objects, sensors = robot_scene(skill.scene)
            sim = robot.simulation(1e-3, scene=objects, sensors=sensors, robot_collision=False)
        else:
            sim = build_world(robot, skill, 1e-3)
        sim.set_state(start)
        return sim

    def floor_block(sim) -> list[int]:
        """computeAllTerms + the raw DART step, per step [ns] (the torque computed outside)."""
        sim.set_state(start)
        if sim.objects:
            sim.reset_scene()
        pm, pd = model.pin_model, model.pin_model.createData()
        world, skel = sim.world, sim.skeleton
        out = []
        kp, kd = 400.0, 40.0
        for k in range(args.steps):
            q, qd = sim.state()
            qr, qdr, qddr = _swing(k * 1e-3)
            model.compute(q, qd)
            u = np.clip(model.M @ (qddr + kd * (qdr - qd) + kp * (qr - q)) + model.h, -sim.tau_max, sim.tau_max)
            skel.setForces(sim._to_dart(u))  # DART's DOF order
            t0 = time.perf_counter_ns()
            pinocchio.computeAllTerms(pm, pd, q, qd)
            world.step()
            out.append(time.perf_counter_ns() - t0)
        return out

    def block(sim, read: bool) -> list[int]:
        sim.set_state(start)
        if sim.objects:
            sim.reset_scene()
        out = []
        kp, kd = 400.0, 40.0
        for k in range(args.steps):
            q, qd = sim.state()
            qr, qdr, qddr = _swing(k * 1e-3)
            model.compute(q, qd)
            u = model.M @ (qddr + kd * (qdr - qd) + kp * (qr - q)) + model.h
            t0 = time.perf_counter_ns()
            sim.step(u)
            if read:
                sim.object_states()
                sim.contacts.wrench_on(("ball",), sim.object_position("ball"))
            out.append(time.perf_counter_ns() - t0)
        return out

    worlds = {"empty": (fresh("empty"), False), "tball-tools": (fresh("tools"), False),
              "tball": (fresh("tball"), False), "tball+read": (fresh("tball"), True)}
    floors = {"empty": worlds["empty"][0], "tball-tools": worlds["tball-tools"][0], "tball": worlds["tball"][0]}
    assert worlds["tball"][0].robot_collision and not worlds["tball-tools"][0].robot_collision
    samples = {k: [] for k in worlds}
    floor_samples = {k: [] for k in floors}
    contacts = []
    landing = None
    touched = set()
    for rep in range(args.reps):
        for name, (sim, read) in worlds.items():
            samples[name] += block(sim, read)
            if name == "tball":
                contacts.append(sim.contacts.count)
                landing = sim.object_position("ball")
        for name, sim in floors.items():
            floor_samples[name] += floor_block(sim)
            if name == "tball":
                touched |= {p for p in sim.contacts.pairs if isinstance(p, tuple)}
    print(f"bench/contact.py: dartpy {dartpy.__version__}, pinocchio {pinocchio.__version__}, "
          f"{args.reps} x {args.steps} steps per world, dt = 1 ms, OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}")
    floor = float(np.median(samples["empty"]))
    print(f"{'world':<12} {'median us':>10} {'p10 us':>8} {'p90 us':>8} {'p99 us':>8} {'x empty':>8}")
    for name, s in samples.items():
        a = np.array(s) / 1e3
        print(f"{name:<12} {np.median(a):10.1f} {np.percentile(a, 10):8.1f} {np.percentile(a, 90):8.1f} "
              f"{np.percentile(a, 99):8.1f} {np.median(a) / (floor / 1e3):8.2f}")
    ratio = float(np.median(samples["tball"])) / floor
    print(f"contact adds {ratio:.2f}x to the DART step of the empty world (target <= 2x): {'MET' if ratio <= 2 else 'NOT MET'}")
    print(f"the robot's collision geometry: {float(np.median(samples['tball'])) / float(np.median(samples['tball-tools'])):.2f}x "
          f"the step of the tools-only world")
    print()
    print("the floor of a world skill's tick: pin.computeAllTerms + raw world.step()")
    base = float(np.median(floor_samples["empty"]))
    print(f"{'world':<12} {'median us':>10} {'p10 us':>8} {'p90 us':>8} {'x empty':>8}")
    for name, s in floor_samples.items():
        a = np.array(s) / 1e3
        print(f"{name:<12} {np.median(a):10.1f} {np.percentile(a, 10):8.1f} {np.percentile(a, 90):8.1f} "
              f"{np.median(a) / (base / 1e3):8.2f}")
    new, old = float(np.median(floor_samples["tball"])), float(np.median(floor_samples["tball-tools"]))
    print(f"new floor of a world skill (robot collides): {new / 1e3:.1f} us, {new / old:.2f}x the old "
          f"(tools only: {old / 1e3:.1f} us), {new / base:.2f}x the robot alone")
    print(f"after each swing: ball at {np.round(landing, 3).tolist()} m, {contacts[-1]} contact points in the last step")
    print(f"pairs in contact during the floor runs of the new world: {sorted(touched)}")
    print(f"machine load (1/5/15 min): {' '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} CPUs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
