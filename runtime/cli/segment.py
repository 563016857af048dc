"""`motorik segment DEMO --library DIR --out SKILL.yaml`: parse a demonstration into a skill.

DEMO is a CSV (header ``t,<channel>,...``), an NPZ (``t``, ``y``, optional ``names``), a
motorik MCAP log (its state channel) or any MCAP file (``--topic`` and ``--field``: JSON or
ROS 2 messages, e.g. ``sensor_msgs/msg/JointState``). The demonstration is smoothed,
segmented into discrete and rhythmic primitives (proposal 2.3.1.2), each segment is fitted by
a DMP and matched against the library in DIR (reused, or added when novel), and the sequence
is written as a sequential skill (hybrid automaton, or ``--graph petri``) with its primitive
files next to it; the skill keeps the demonstration's timing (its rests are hold modes).

``--robot NAME`` checks the channel names against the robot's joints (they select the joint
indices of the skill) and the values against its joint limits (units: radians / metres).
``--robot NAME --frame FRAME`` reads a task-space demonstration instead: channels ``x, y, z``
(any order), the frame's position [m] in the robot's base frame, e.g. a tracked hand; the
skill's primitives drive that frame of that robot.
``--boundaries FILE.json`` lists the segments as ``{"start", "end", "kind", "primitive",
"confidence"}``; ``--plot out.png`` shows the demonstration, the boundaries and the kinematic
reproduction of the emitted skill.

Exit status: 0 on success; 1 when the demonstration has no segments (e.g. a flat signal:
the reason is printed); 2 for bad input (printed as one ``motorik: file:line: ...`` line).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys

import numpy as np


EPILOG = """demonstration formats:
  CSV   a header row 't,<joint or axis name>,...', then one row per sample: time [s]
        (strictly increasing; uniform or not) and one position per channel [rad or m].
        Blank lines and lines starting with '#' are skipped. Example (planar2's joints):

            t,joint1,joint2
            0.000,0.300,-0.400
            0.004,0.300,-0.400
            0.008,0.301,-0.399

        Missing cells (empty or nan) are refused unless --max-gap N lets runs of at most N
        be interpolated; every error names file:line:column.
        Task space (--robot R --frame F): the columns are t,x,y,z (any order), the frame's
        position [m] in the robot's base frame, e.g. a tracked hand:

            motorik segment hand.csv --robot panda --frame panda_hand --library lib --out draw.yaml
  NPZ   numpy.savez with arrays t (T,) [s] and y (T, n), optional names (n,).
  MCAP  a motorik log: its motorik/<robot>/state channel (joint names from its metadata);
        any other MCAP: --topic TOPIC and --field PATH (dotted names, [i] or [a:b], several
        comma-separated; JSON or ROS 2 CDR messages). A sensor_msgs/msg/JointState topic
        needs no --field and names the channels by the messages' joint names:

            motorik segment bag.mcap --topic /joint_states --library lib --out skill.yaml
            motorik segment hand.mcap --topic /hand/pose --field pose.position.x,pose.position.y ...

        Time is the log time, or --time-field (e.g. header.stamp), from the first message.
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = EPILOG
    parser.add_argument("demo", metavar="DEMO", help="demonstration: .csv, .npz or .mcap (see below)")
    parser.add_argument("--topic", metavar="TOPIC", help="MCAP: the topic holding the positions (default: motorik's state channel)")
    parser.add_argument("--field", metavar="PATH", help="MCAP: field path(s) of the positions in the topic's messages")
    parser.add_argument("--time-field", metavar="PATH", help="MCAP: field path of a time stamp (default: the log time)")
    parser.add_argument("--library", required=True, metavar="DIR", help="primitive library directory (created if missing)")
    parser.add_argument("--out", required=True, metavar="SKILL.yaml", help="skill file to write")
    parser.add_argument("--plot", metavar="PNG", help="figure: demonstration, boundaries, reproduction")
    parser.add_argument("--boundaries", metavar="JSON", help="write the segments as JSON")
    parser.add_argument("--robot", metavar="NAME", help="robot to check joint names and limits against")
    parser.add_argument("--frame", metavar="FRAME",
                        help="task space: the demonstration is this robot frame's position (channels x, y, z [m]); "
                             "needs --robot")
    parser.add_argument("--threshold", type=float, default=0.15,
                        help="library match distance at or below which a stored primitive is reused (default 0.15)")
    parser.add_argument("--graph", choices=("automaton", "petri"), default="automaton", help="task-graph type")
    parser.add_argument("--max-gap", type=int, default=0, metavar="N",
                        help="interpolate runs of at most N missing values per column (default 0: refuse)")
    parser.add_argument("--min-duration", type=float, default=0.15, metavar="S", help="shortest segment [s]")


def _read(args):
    from motorik.primitives import PrimitiveError
    from motorik.primitives.demo_io import read_demonstration

    path = args.demo
    ext = os.path.splitext(path)[1].lower()
    if ext == ".mcap":
        from motorik.runtime.io.log.demo_mcap import read_mcap_demonstration

        return read_mcap_demonstration(path, robot=args.robot, topic=args.topic, field=args.field,
                                       time_field=args.time_field)
    if args.topic or args.field or args.time_field:
        raise PrimitiveError(f"{path}: --topic/--field/--time-field apply to MCAP files; expected a .mcap file")
    if not os.path.exists(path):
        raise PrimitiveError(f"{path}: no such file")
    return read_demonstration(path, max_gap=args.max_gap)


def _check_robot(demo, robot_name: str):
    """Joint indices of the demo's channels on the robot; names and limits checked."""
    from motorik.primitives import PrimitiveError
    from motorik.robots import load_robot

    model = load_robot(robot_name).model
    names = list(model.joint_names)
    if all(n in names for n in demo.names):
        idx = [names.index(n) for n in demo.names]
    elif all(n.startswith("q") and n[1:].isdigit() and int(n[1:]) < len(names) for n in demo.names):
        idx = [int(n[1:]) for n in demo.names]
    else:
        bad = [n for n in demo.names if n not in names]
        raise PrimitiveError(f"{demo.source}: channel(s) {', '.join(map(repr, bad))} are not joints of robot "
                             f"'{robot_name}'; its joints are {', '.join(names)}")
    lo, hi = model.q_lower[idx], model.q_upper[idx]
    span = np.where(np.isfinite(hi - lo), hi - lo, np.inf)
    margin = 0.1 * span
    for j, name in enumerate(demo.names):
        ymin, ymax = float(demo.y[:, j].min()), float(demo.y[:, j].max())
        if ymin < lo[j] - margin[j] or ymax > hi[j] + margin[j]:
            raise PrimitiveError(
                f"{demo.source}: channel {name!r} spans [{ymin:.4g}, {ymax:.4g}], outside joint '{name}' limits "
                f"[{lo[j]:.4g}, {hi[j]:.4g}] of robot '{robot_name}'; expected radians (or metres), not degrees")
    return idx


FRAME_CHANNELS = ("x", "y", "z")
REACH_MAX = 3.0  # [m] from the base: farther is no arm's workspace (and likely millimetres)


def _check_frame(demo, robot_name: str, frame: str):
    """The demonstration as the position of `frame` of the robot: its channels put in x, y, z order."""
    from motorik.primitives import PrimitiveError
    from motorik.robots import load_robot
    from motorik.tasks.errors import did_you_mean

    model = load_robot(robot_name).model
    frames = list(model.frame_names)
    if frame not in frames:
        raise PrimitiveError(f"--frame: robot '{robot_name}' has no frame {frame!r}{did_you_mean(frame, frames)}")
    names = [n.lower() for n in demo.names]
    if sorted(names) != sorted(FRAME_CHANNELS):
        extra = " (orientation channels are not read yet: give the position)" if len(names) > 3 else ""
        raise PrimitiveError(f"{demo.source}: a task-space demonstration (--frame) has the channels x, y, z "
                             f"(the frame's position [m]); got {', '.join(demo.names)}{extra}")
    order = [names.index(c) for c in FRAME_CHANNELS]
    demo = dataclasses.replace(demo, y=demo.y[:, order], names=FRAME_CHANNELS)
    far = float(np.abs(demo.y).max())
    if far > REACH_MAX:
        raise PrimitiveError(f"{demo.source}: a position of {far:.4g} from the base is beyond any arm's reach "
                             f"({REACH_MAX} m); expected metres, not millimetres")
    return demo


def _plot(path: str, demo, parsed, sk, command: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from motorik.tasks.sequence import replay_kinematic

    seg = parsed.segmentation
    fig, axes = plt.subplots(demo.n_dims, 1, figsize=(10, 2.2 * demo.n_dims + 0.8), sharex=True, squeeze=False)
    rep = None
    if sk is not None:  # the skill runs on the demonstration's clock from its first sample
        dt = float(np.median(np.diff(demo.t)))
        tr, yr, _ = replay_kinematic(sk.skill, seg.y[0], dt, sk.duration)
        rep = (tr + sk.t0, yr)
    colors = {"discrete": "tab:blue", "rhythmic": "tab:orange"}
    for j, ax in enumerate(axes[:, 0]):
        ax.plot(demo.t, demo.y[:, j], ".", ms=1.5, color="0.6", label="demonstration")
        ax.plot(seg.t, seg.y[:, j], color="k", lw=0.8, label="smoothed")
        if rep is not None:
            ax.plot(rep[0], rep[1][:, j], "--", color="tab:red", lw=1.0, label="reproduction (emitted skill)")
        for s in seg.segments:
            ax.axvspan(s.start, s.end, color=colors[s.kind], alpha=0.08)
        for b in seg.boundaries:
            ax.axvline(b.t, color="tab:green", alpha=0.3 + 0.7 * b.confidence, lw=1.2)
        ax.set_ylabel(demo.names[j])
    axes[0, 0].legend(loc="upper right", fontsize=7)
    axes[-1, 0].set_xlabel("t [s]  (shading: blue discrete, orange rhythmic; green lines: boundaries, opacity = confidence)")
    fig.suptitle(command, fontsize=8)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    from motorik.primitives import PrimitiveError, PrimitiveLibrary
    from motorik.primitives.parse import parse_demonstration
    from motorik.tasks.sequence import sequential_skill

    demo = _read(args)
    if args.frame and not args.robot:
        raise PrimitiveError("--frame names a frame of a robot: give --robot too")
    frame = args.frame
    if frame:
        demo = _check_frame(demo, args.robot, frame)
    joints = _check_robot(demo, args.robot) if args.robot and not frame else None
    library = PrimitiveLibrary(args.library)
    parsed = parse_demonstration(demo, library, args.threshold, min_duration=args.min_duration)
    table = parsed.boundaries_table()
    if args.boundaries:
        with open(args.boundaries, "w", encoding="utf-8") as fh:
            json.dump(table if parsed.reason is None else {"segments": [], "reason": parsed.reason}, fh, indent=1)
    command = "motorik segment " + " ".join(sys.argv[2:] if len(sys.argv) > 2 and sys.argv[1] == "segment" else [args.demo])
    if parsed.reason is not None:
        print(f"motorik segment: {demo.source}: no segments: {parsed.reason}", file=sys.stderr)
        if args.plot:
            _plot(args.plot, demo, parsed, None, command)
        return 1
    out = os.path.abspath(args.out)
    name = os.path.splitext(os.path.basename(out))[0]
    robot = args.robot or "generic"
    sk = sequential_skill(parsed.sequence, name=name, robot=robot, out_dir=os.path.dirname(out), joints=joints,
                          frame=frame, graph=args.graph, description=f"parsed from {demo.source} by motorik segment")
    with open(out, "w", encoding="utf-8") as fh:
        fh.write(sk.text)
    for row in table:
        print(f"{row['start']:8.3f} {row['end']:8.3f}  {row['kind']:9s} {row['primitive']:16s} confidence {row['confidence']:.2f}")
    reused = sum(1 for it in parsed.items if it.reused)
    print(f"{len(table)} segments, {reused} reused from {args.library}, library now {len(library)} primitives; wrote {args.out}")
    if args.plot:
        _plot(args.plot, demo, parsed, sk, command)
    return 0
