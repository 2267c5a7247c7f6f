"""The calibration subcommands of ``trax-gym`` (registered by :func:`add_commands`).

    trax-gym calibration-drives --profile P --out DIR [--seed N] [--only calibration,...]
    trax-gym calibrate LOG... --profile P --out calibrated.yaml [--plots DIR]
    trax-gym identify LOG... --profile P --out identified.yaml [--plots DIR]
    trax-gym replay LOG [--profile P] [--scenario S] --out DIR
    trax-gym export LOG --to mcap [--out FILE.mcap] [--scenario S]
    trax-gym export RUN --to mcap [--out DIR]
    trax-gym import BAG --odom TOPIC [--scan TOPIC] [--cmd TOPIC] [--joints TOPIC] --out LOG

LOG may be a drive log or a folder of them (``*.jsonl``); each command picks the drives it
needs by the name in their headers and ignores the others.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from trax_gym.extras import require


def add_commands(sub) -> None:  # sub: argparse's _SubParsersAction
    """Add ``calibration-drives``, ``calibrate`` and ``identify`` to the ``trax-gym`` parser."""
    drives = sub.add_parser(
        "calibration-drives", help="run the calibration drives of thesis §3–§4 in the simulator"
    )
    drives.add_argument("--profile", default="trax", help="vehicle profile name or YAML file")
    drives.add_argument("--out", required=True, help="folder for the drive logs")
    drives.add_argument("--seed", type=int, default=0, help="seed of the drives' randomness")
    drives.add_argument(
        "--only",
        default="calibration,identification,validation",
        help="comma-separated groups: calibration, identification, validation",
    )
    cal = sub.add_parser("calibrate", help="wheel radii, wheel base and twist check (thesis §3)")
    cal.add_argument("logs", nargs="+", help="drive logs or folders of them")
    cal.add_argument("--profile", default="trax", help="profile the chair was driven with")
    cal.add_argument("--out", required=True, help="calibrated profile YAML to write")
    cal.add_argument("--plots", help="draw twist.png into this folder (needs the render extra)")
    ident = sub.add_parser("identify", help="speed and steering models (thesis §4)")
    ident.add_argument("logs", nargs="+", help="drive logs or folders of them")
    ident.add_argument("--profile", default="trax", help="profile (calibrated) to start from")
    ident.add_argument("--out", required=True, help="identified profile YAML to write")
    ident.add_argument(
        "--plots", help="draw the fit plots into this folder (needs the render extra)"
    )
    ident.add_argument(
        "--compare",
        action="append",
        default=[],
        help="also score this profile's predictions on the held-out drives (repeatable)",
    )
    rep = sub.add_parser(
        "replay", help="re-simulate a drive log's commands and compare with what was logged"
    )
    rep.add_argument("log", help="drive log to replay")
    rep.add_argument("--profile", help="profile to simulate (default: the one the log names)")
    rep.add_argument("--scenario", help="scenario name or YAML whose map to replay on")
    rep.add_argument("--out", required=True, help="folder for the replayed log, errors and plots")
    rep.set_defaults(handler=_replay)
    exp = sub.add_parser(
        "export", help="write a drive log or a benchmark run as MCAP with Foxglove's schemas"
    )
    exp.add_argument(
        "log", help="drive log, or a benchmark run (its folder or episodes.jsonl) to export"
    )
    exp.add_argument("--to", required=True, choices=["mcap"], help="format to write")
    exp.add_argument(
        "--out",
        help="file to write (default: the log's name with .mcap); for a run, the folder for one "
        "file per episode (default: RUN/mcap)",
    )
    exp.add_argument(
        "--scenario", help="scenario whose map, path and checkpoints to include (drive logs)"
    )
    exp.set_defaults(handler=_export)
    imp = sub.add_parser("import", help="read a ROS 1 or ROS 2 bag into a drive log")
    imp.add_argument("bag", help="ROS 1 .bag file or ROS 2 bag folder")
    imp.add_argument("--odom", required=True, help="nav_msgs/Odometry topic (one frame each)")
    imp.add_argument("--scan", help="sensor_msgs/LaserScan topic")
    imp.add_argument("--cmd", help="command topic: Float64MultiArray (u1, u2) or Twist")
    imp.add_argument("--joints", help="sensor_msgs/JointState topic of the wheels (→ counts)")
    imp.add_argument(
        "--wheels", default="right_wheel,left_wheel", help="the right and left wheel joints"
    )
    imp.add_argument("--events", help="std_msgs/String topic of events and notes")
    imp.add_argument("--profile", default="trax", help="profile of the robot (wheel n, name)")
    imp.add_argument("--meta", default="{}", help='header meta as JSON, e.g. {"drive": "wall"}')
    imp.add_argument("--out", required=True, help="drive log to write")
    imp.set_defaults(handler=_import)
    drives.set_defaults(handler=_drives)
    cal.set_defaults(handler=_calibrate)
    ident.set_defaults(handler=_identify)


def _logs(items: list[str]):
    from trax_gym.chair.drive_log import read_drive_log

    files: list[Path] = []
    for item in items:
        p = Path(item)
        if p.is_dir():
            found = sorted(p.glob("*.jsonl"))
            if not found:
                raise FileNotFoundError(f"{p}: no drive logs (*.jsonl) in this folder")
            files += found
        else:
            files.append(p)
    return [read_drive_log(f) for f in files]


def _drives(args: argparse.Namespace) -> int:
    from trax_gym.calibration.drives import run_calibration_drives
    from trax_gym.vehicle import load_profile

    profile = load_profile(args.profile)
    groups = tuple(g.strip() for g in args.only.split(",") if g.strip())
    bad = set(groups) - {"calibration", "identification", "validation"}
    if bad:
        raise ValueError(f"--only: unknown group(s) {sorted(bad)}")
    paths = run_calibration_drives(profile, args.out, args.seed, which=groups)
    print(
        f"wrote {len(paths)} drive logs to {args.out} (profile '{profile.name}', seed {args.seed}):"
    )
    for p in paths:
        print(f"  {p.name}")
    return 0


def _calibrate(args: argparse.Namespace) -> int:
    from trax_gym.calibration.odometry import calibrate, end_point_error, odometry_poses, split_logs
    from trax_gym.vehicle import load_profile

    if args.plots:
        require("render", "calibrate --plots")

    profile = load_profile(args.profile)
    logs = _logs(args.logs)
    cal = calibrate(logs, profile)
    r, b, a = cal.radii, cal.before, cal.after
    print(f"trax-gym calibrate: {len(logs)} logs, profile '{profile.name}'")
    print(
        f"  wheel radii (3.2): right {r.radius_right:.5f} m, left {r.radius_left:.5f} m "
        f"(nominal {b.radius_right:.5f}, {b.radius_left:.5f}) from {r.samples} frames over "
        f"{r.distance:.2f} m at the wall"
    )
    if cal.refined_radii:
        print(f"  refined by the twist:  right {a.radius_right:.5f} m, left {a.radius_left:.5f} m")
    per = ", ".join(f"{d} {v:.5f}" for d, v in cal.track.per_log)
    print(f"  wheel base (3.3): {a.track:.5f} m (nominal {b.track:.5f}; per drive {per})")
    which = (
        "the validation laps" if cal.independent else "the fitted laps (no validation laps given)"
    )
    print(f"  twist on {which}:")
    print(f"  before: {cal.diagnosis_before.describe()}")
    print(f"  after:  {cal.diagnosis_after.describe()}")
    for loop in split_logs(logs).get("loop", []):
        if loop.truth is not None and loop.counts is not None:
            before = end_point_error(loop, odometry_poses(loop, b))
            after = end_point_error(loop, odometry_poses(loop, a))
            length = loop.header.meta.get("route_length", 0) * loop.header.meta.get("laps", 0)
            print(
                f"  {loop.path.name}: end-point odometry error after {length:.1f} m: "
                f"{before:.3f} m before, {after:.3f} m after calibration (from the counts)"
            )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    cal.profile.to_yaml(out)
    if not args.plots:
        print(f"wrote {out}")
        return 0
    from trax_gym.calibration.plots import plot_twist

    plots = Path(args.plots)
    plots.mkdir(parents=True, exist_ok=True)
    checks = [c for c in split_logs(logs)["circle"] if c.path in cal.validated_on]
    png = plot_twist(plots / "twist.png", checks, cal, profile)
    print(f"wrote {out} and {png}")
    return 0


def _identify(args: argparse.Namespace) -> int:
    from trax_gym.calibration.identification import identify, prediction_errors, rms
    from trax_gym.calibration.odometry import OdometryParameters, split_logs
    from trax_gym.vehicle import load_profile

    if args.plots:
        require("render", "identify --plots")

    profile = load_profile(args.profile)
    logs = _logs(args.logs)
    res = identify(logs, profile)
    s, st = res.speed, res.steering.model
    m = s.model
    print(f"trax-gym identify: {len(logs)} logs, starting from profile '{profile.name}'")
    print(
        f"  speed (4.2): A1 = {m.a1:.4f} ± {s.a1_std:.4f}, A2 = {m.a2:.3f} ± {s.a2_std:.3f}, "
        f"u1_stop = {m.u1_stop:.3f}, u1_sat = {m.u1_sat:.3f}"
        f"{'' if s.saturated else ' (saturation not reached)'}; V(0.15) = "
        f"{float(m.steady_speed(0.15)):.3f} m/s"
    )
    print(
        f"  drive-to-drive speed factors {', '.join(f'{f:.3f}' for f in s.factors)} → "
        f"spread [{s.spread[0]:.3f}, {s.spread[1]:.3f}]"
    )
    for f in res.acceleration:
        print(
            f"  acceleration u1 = {f.u1:.2f}: {f.kind:11s} τ = {f.time_constant:.2f} s, "
            f"a = {f.ramp_rate:.2f} m/s², RMS {f.rms[0]:.4f} / {f.rms[1]:.4f} m/s"
        )
    acc = res.profile.acceleration
    print(
        f"  → time_constant {list(map(lambda v: round(v, 3), acc.time_constant))} s, "
        f"ramp_rate {list(map(lambda v: round(v, 3), acc.ramp_rate))} m/s², "
        f"linear below u1 = {acc.linear_below_u1:.2f}"
    )
    for name, side in (("right", st.right), ("left", st.left)):
        print(
            f"  steering {name:5s} (4.5): C1 = {side.c1:.4f}, C2 = {side.c2:.2f}, "
            f"C3 = {side.c3:+.4f}, C4 = {side.c4:+.4f}"
        )
    print(
        f"  dead band ±{st.dead_band:.4f}, saturation u2 ≤ {st.u2_right_sat:.3f} "
        f"(φ = {st.phi_right_max:.3f} rad) and u2 ≥ {st.u2_left_sat:.3f} "
        f"(φ = {st.phi_left_max:.3f} rad); u1 coupling k = {st.u1_coupling:.2f}"
        f"{'' if res.steering.coupling_fitted else ' (kept: one u1 only)'}; "
        f"drift std {st.drift_std:.4f} rad"
    )
    dyn = res.dynamics
    if dyn is not None:
        for name in ("left", "right"):
            if name in dyn.delay:
                print(
                    f"  steering {name:5s} dynamics: delay {dyn.delay[name].describe('s')}, "
                    f"slew {dyn.slew[name].describe('rad/s')}"
                )
        if dyn.max_drop is not None and dyn.turn_delay is not None:
            print(
                f"  slow-down in turns: drop at full lock {dyn.max_drop.describe('')}, delay per "
                f"drive {dyn.turn_delay.describe('s')}"
            )
        if dyn.braking is not None:
            print(f"  braking τ per drive (the stops): {dyn.braking.describe('s')}")
        if not dyn.steps:
            print("  no steering_step drives: steering delay, slew and slow-down kept")
    held = split_logs(logs).get("random", [])
    if held:
        odo = OdometryParameters.of(profile)
        scored = [(profile.name, profile)] + [(c, load_profile(c)) for c in args.compare]
        scored.append(("identified", res.profile))
        errs = [(name, prediction_errors(held, p, odometry=odo)) for name, p in scored]
        print(
            f"  held-out prediction (speed model + steering model + tricycle, as the planner's "
            f"rollouts), RMS position error 3 s ahead over {len(errs[0][1])} starts of "
            f"{len(held)} drives: " + ", ".join(f"{rms(e):.3f} m {name}" for name, e in errs)
        )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    res.profile.to_yaml(out)
    if not args.plots:
        print(f"wrote {out}")
        return 0
    from trax_gym.calibration.plots import plot_acceleration, plot_speed, plot_steering

    plots = Path(args.plots)
    plots.mkdir(parents=True, exist_ok=True)
    pngs = [
        plot_speed(plots / "speed_model.png", res),
        plot_steering(plots / "steering_model.png", res),
    ]
    if res.acceleration:
        pngs.append(plot_acceleration(plots / "acceleration.png", res))
    print(f"wrote {out} and {', '.join(map(str, pngs))}")
    return 0


def _replay(args: argparse.Namespace) -> int:
    from trax_gym.calibration.replay import describe, replay
    from trax_gym.vehicle import load_profile

    profile = load_profile(args.profile) if args.profile else None
    report = replay(args.log, args.out, profile=profile, scenario=args.scenario)
    print(f"trax-gym replay: {args.log}")
    for line in describe(report):
        print(line)
    print(f"wrote {', '.join(str(p) for p in report.files)}")
    return 0


def _export(args: argparse.Namespace) -> int:
    from trax_gym.formats.mcap_export import default_out, export_mcap
    from trax_gym.formats.mcap_run import export_run_mcap, is_run

    if is_run(args.log):
        if args.scenario:
            raise ValueError("--scenario: a run's episodes name their own scenarios")
        written = export_run_mcap(args.log, args.out)
        messages = sum(sum(c.values()) for c in written.values())
        folder = next(iter(written)).parent
        print(f"wrote {len(written)} episodes into {folder} ({messages} messages)")
        return 0
    out = args.out or default_out(args.log)
    counts = export_mcap(args.log, out, scenario=args.scenario)
    print(f"wrote {out}: " + ", ".join(f"{t} {n}" for t, n in sorted(counts.items())))
    return 0


def _import(args: argparse.Namespace) -> int:
    import json

    from trax_gym.formats.rosbag_import import import_bag
    from trax_gym.vehicle import load_profile

    try:
        meta = json.loads(args.meta)
    except json.JSONDecodeError as exc:
        raise ValueError(f"--meta: not JSON ({exc}): {args.meta!r}") from None
    if not isinstance(meta, dict):
        raise ValueError(f"--meta: must be a JSON object, got {args.meta!r}")
    wheels = tuple(w.strip() for w in args.wheels.split(","))
    if len(wheels) != 2 or not all(wheels):
        raise ValueError(f"--wheels: must be two joint names RIGHT,LEFT, got {args.wheels!r}")
    log = import_bag(
        args.bag,
        args.out,
        odom=args.odom,
        scan=args.scan,
        cmd=args.cmd,
        joints=args.joints,
        wheels=(wheels[0], wheels[1]),
        events=args.events,
        profile=load_profile(args.profile),
        meta=meta,
    )
    print(
        f"wrote {args.out}: {len(log)} frames over {log.t[-1] - log.t[0]:.1f} s "
        f"(period {log.header.control_period} s), "
        f"{'no' if log.ranges is None else log.ranges.shape[1]} beams, "
        f"{'no ' if log.counts is None else ''}counts, {len(log.events)} events"
    )
    return 0
