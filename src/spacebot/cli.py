"""``spacebot`` command line (interfaces.md section 1)."""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from .config import ConfigError


SET_HELP = ("override one config value, dotted from its top-level key, the value as YAML "
            "(repeatable; e.g. --set time.actuation_delay_ticks=1); recorded in the bag's metadata")


def _write_metrics(metrics: dict, path: str | None) -> None:
    text = json.dumps(metrics, indent=2)
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(text + "\n")


def cmd_sim(args) -> int:
    from .runner.sim import run_sim
    res = run_sim(args.scenario, seed=args.seed, duration=args.duration, record=args.record,
                  config_dir=args.config, progress=(not args.quiet) and sys.stderr.isatty(),
                  overrides=_overrides(args))
    _write_metrics(res.metrics, args.metrics)
    if not args.quiet:
        print(json.dumps(res.metrics, indent=2))
    return 0


def cmd_launch(args) -> int:
    from .runner.launch import launch, parse_compose
    return launch(args.scenario, seed=args.seed, record=args.record, metrics=args.metrics,
                  duration=args.duration, realtime=args.realtime, pace=args.pace, config_dir=args.config,
                  run_dir=args.run_dir, quiet=args.quiet, overrides=_overrides(args), sched=args.sched,
                  compose=parse_compose(args.compose))


def _overrides(args) -> list:
    from .config import parse_override
    return [parse_override(text) for text in args.set or ()]


def cmd_analyze(args) -> int:
    from .bag.analyze import health_from_bag, metrics_from_bag, summary
    from .config import Config
    cfg = Config(args.config)
    m = metrics_from_bag(args.bag, cfg)
    without = metrics_from_bag(args.compare, cfg) if args.compare else None
    _write_metrics(m, args.metrics)
    text = "\n".join(summary(m, without, health_from_bag(args.bag))) + "\n"
    if args.out:
        from .bag.figures import write_figures
        Path(args.out).mkdir(parents=True, exist_ok=True)
        (Path(args.out) / "metrics.json").write_text(json.dumps(m, indent=2) + "\n")
        if without is not None:
            (Path(args.out) / "metrics_compare.json").write_text(json.dumps(without, indent=2) + "\n")
        (Path(args.out) / "summary.txt").write_text(text)
        files = write_figures(args.bag, args.out, args.compare)
        print(f"figures: {', '.join(str(f) for f in files)}", file=sys.stderr)
    print(text, end="", file=sys.stderr)          # (stdout: the metrics JSON alone, for scripts)
    print(json.dumps(m, indent=2))
    return 0


def cmd_bench(args) -> int:
    from .bench import run_bench
    # the JSON alone on stdout: whatever else the run writes there (Fast DDS logs its
    # errors to stdout, e.g. a shared-memory port it cannot lock, in this process or in a
    # child that inherited the descriptor) goes to stderr
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(2, 1)
    try:
        result = run_bench(args.component, config_dir=args.config, repeat=args.repeat)
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)
    print(json.dumps(result, indent=2))
    return 0


def _seeds(text: str) -> list[int]:
    """'20' -> 1..20; '3-7' -> 3..7; '1,4,9' -> those."""
    try:
        if "," in text:
            seeds = [int(x) for x in text.split(",")]
        elif "-" in text:
            a, b = (int(x) for x in text.split("-"))
            seeds = list(range(a, b + 1))
        else:
            seeds = list(range(1, int(text) + 1))
    except ValueError:
        seeds = []
    if not seeds or min(seeds) < 0:
        raise ValueError(f"--seeds: expected N >= 1, A-B (0 <= A <= B) or a comma list, got {text!r}")
    return seeds


def cmd_filters(args) -> int:
    from .runner.filters import monte_carlo
    res = monte_carlo(args.scenario, _seeds(args.seeds), duration=args.duration, skip_s=args.skip,
                      config_dir=args.config, jobs=args.jobs, progress=sys.stderr.isatty())
    _write_metrics(res, args.out)
    print(json.dumps({k: v for k, v in res.items() if k != "per_seed"}, indent=2))
    return 0


def cmd_calibrate(args) -> int:
    from .bag.calibrate import calibrate
    from .config import Config
    from .observer.calibration import CalibrationRule
    rep = calibrate(args.bags, args.out, Config(args.config),
                    CalibrationRule(margin=args.margin, n_sigma=args.n_sigma, skip_s=args.skip), link=args.link)
    print(json.dumps(rep, indent=2))
    print(f"thresholds written to {args.out}", file=sys.stderr)
    return 0


def cmd_sweep(args) -> int:
    from .config import Config
    from .runner import sweeps
    prog = sys.stderr.isatty()
    if args.contacts is None:
        args.contacts = 40 if args.kind == "reaction" else 50
    if args.contacts < 1:
        raise ValueError(f"--contacts: expected a positive number, got {args.contacts}")
    if args.set:      # every run of the sweep on the config with the overrides
        args.config = Config(args.config).with_overrides(_overrides(args))
    if args.kind == "false-alarms":
        res = sweeps.false_alarm_sweep(args.scenarios or sweeps.default_scenarios(args.config), _seeds(args.seeds),
                                       args.duration, args.config, args.jobs, prog)
        print(sweeps.table(res["runs"], ["scenario", "seed", "duration_s", "alarms", "peak_ratio", "peak_component",
                                         "force_peak_ratio"]))
        print(f"total alarm activations: {res['total_alarms']} in {res['simulated_s']:.0f} s of contact-free "
              f"motion; largest |r|/threshold: {res['max_peak_ratio']:.3f}"
              + (f"; largest f_ext_t period mean / force_threshold: {res['max_force_peak_ratio']:.3f}"
                 if res["max_force_peak_ratio"] is not None else ""))
    elif args.kind == "delay":
        try:
            delays = [int(x) for x in args.delays.split(",")]
        except ValueError:
            raise ValueError(f"--delays: expected a comma list of ticks, got {args.delays!r}") from None
        res = sweeps.delay_sweep(args.scenarios or sweeps.default_scenarios(args.config, sweeps.DEFAULT_DELAY_SCENARIOS),
                                 delays, args.config, args.jobs, prog)
        print(sweeps.table(res["runs"], ["scenario", "delay_ticks", "duration_s", "false_alarms",
                                         "max_attitude_error_rad", "detected", "isolated_link", "peak_contact_force_N"]))
        print("no false alarm up to (ticks of actuation delay): " + ", ".join(
            f"{k} {v if v is not None else 'none'}" for k, v in res["tolerated_ticks"].items()))
        mdl = res["model"]
        if "error" in mdl:
            print(f"delay model of the nominal joint PD: not computed ({mdl['error']})")
        else:
            up_to = mdl["stable_up_to_ticks"]
            print(f"delay model of the nominal joint PD ({mdl['path']}; control/margin.py): worst spectral "
                  "radius " + ", ".join(f"{r:.4f} at {d}" for d, r in mdl["worst_spectral_radius"].items())
                  + f"; stable up to {up_to if up_to is not None else 'none'}")
    elif args.kind == "reaction":
        from .runner import reaction_sweep as rs
        try:
            latches = [float(x) for x in args.latches.split(",")]
        except ValueError:
            raise ValueError(f"--latches: expected a comma list of seconds, got {args.latches!r}") from None
        res = rs.reaction_sweep(args.contacts, args.seed, latches, args.config, args.jobs, prog,
                                obstacle=args.obstacle)
        print(rs.policy_table(res["policies"]))
    else:
        res = sweeps.isolation_sweep(args.contacts, args.seed, args.config, args.jobs, prog, noise=not args.no_noise)
        print(sweeps.table(res["rows"], ["i", "link", "force_N", "isolated_link", "detection_delay_s",
                                         "isolation_error_max_m", "isolation_error_rms_m", "force_error_rel_rms",
                                         "likelihood_gap", "error_at_settle_m", "crb_at_settle_m",
                                         "point_sigma_at_settle_m", "link_settled_after_s", "link_at_latch",
                                         "force_angle_at_latch_deg"]))
        print(f"wrong link: {res['wrong_link']}, of which {res['wrong_link_at_likelihood_limit']} at the likelihood limit "
              "(likelihood_gap >= 0: the estimate explains the data at least as well as the true point)")
        print(f"right link: {100 * res['right_link_fraction']:.0f} %, detected: {100 * res['detected_fraction']:.0f} %, "
              f"median isolation error (max over the settled window): {1e3 * res['median_isolation_error_max_m']:.2f} mm "
              f"(RMS: {1e3 * res['median_isolation_error_rms_m']:.2f} mm), median force error {100 * res['median_force_error_rel_rms']:.1f} %")
        print(f"at the start of the settled window (detection + 0.25 s): median error {1e3 * res['median_error_at_settle_m']:.2f} mm, "
              f"median Cramer-Rao bound {1e3 * res['median_crb_at_settle_m']:.2f} mm (the least RMS error the residual noise allows)")
        cal = res["normalized_error_at_settle"]
        if cal:
            print(f"the isolator's point_sigma at settle: median {1e3 * res['median_point_sigma_at_settle_m']:.2f} mm; "
                  f"error / point_sigma over {cal['contacts']} contacts: median {cal['median']:.2f}, RMS {cal['rms']:.2f}, "
                  f"90th percentile {cal['p90']:.2f} (a calibrated sigma: RMS 1)")
        fc = res["force_covariance_calibration"]
        if fc:
            print(f"the isolator's force_covariance at settle over {fc['contacts']} contacts: squared Mahalanobis "
                  f"distance of the force error median {fc['median_mahalanobis2']:.2f} ({fc['chi2_3_median']:.2f} "
                  f"calibrated), {100 * fc['within_chi2_3_95_fraction']:.0f} % within chi-square(3)'s 95 % bound")
        ls, ang = res["link_settled_after_s"], res["force_angle_at_latch_deg"]
        if ls is not None and ang is not None:      # (none: no contact detected, or none lasting past the latch)
            print(f"isolated link after detection: last change after {1e3 * ls['median']:.0f} ms median, "
                  f"{1e3 * ls['p90']:.0f} ms p90, {1e3 * ls['max']:.0f} ms max; at the escape latch "
                  f"(detection + {1e3 * res['escape_settle_time_s']:.0f} ms, or later while "
                  f"mode_switcher.escape_period_mean_wait passes over an estimate with no f_ext_t period mean) "
                  f"the right link in "
                  f"{100 * res['right_link_at_latch_fraction']:.0f} % of the contacts, its force "
                  f"{ang['median']:.1f} deg from the true one median, {ang['p90']:.1f} deg p90, {ang['max']:.1f} max")
        print("per link (median max error / median bound at settle):  " + ",  ".join(
            f"{k} {1e3 * v['median_error_max_m']:.1f}/{1e3 * v['median_crb_at_settle_m']:.1f} mm" for k, v in res["per_link"].items()))
    if args.set:
        res["config_overrides"] = [[k, v] for k, v in args.config.overrides]
    _write_metrics(res, args.out)
    return 0


def cmd_replay(args) -> int:
    from .nodes.replay import replay
    counts = replay(args.bag, args.topics, args.rate, args.clock, args.wait, progress=sys.stderr.isatty(),
                    sync=args.sync, settle_s=args.settle)
    print(json.dumps({"published": counts}, indent=2))
    return 0


def cmd_echo(args) -> int:
    from .nodes.echo import echo
    echo(args.topic, args.count, args.timeout, args.fields, args.json)
    return 0


def cmd_graph(args) -> int:
    from .nodes.graph import main as graph_main
    return graph_main(args.wait, args.json, args.check)


def cmd_recover(args) -> int:
    from .bag.recover import recover
    print(json.dumps(recover(args.bag, args.out), indent=2))
    return 0


def cmd_node(args) -> int:
    from .nodes import registry
    return registry.run_node(args.names, args.ros_args)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="spacebot", description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=None, help="config directory (default: the repo's config/)")
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("sim", help="closed loop in one process (no DDS)")
    p.add_argument("--scenario", required=True, help="scenario YAML (config/scenarios/*.yaml)")
    p.add_argument("--seed", type=int, default=None, help="overrides the scenario's seed")
    p.add_argument("--record", default=None, metavar="DIR", help="write a rosbag2 (MCAP) directory")
    p.add_argument("--metrics", default=None, metavar="FILE", help="write the metrics JSON")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="simulated seconds")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no metrics on stdout")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help=SET_HELP)
    p.set_defaults(func=cmd_sim)
    p = sub.add_parser("launch", help="every node as its own process on one ROS 2 graph "
                                      "(--compose: groups of nodes per process)")
    p.add_argument("--scenario", required=True)
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--record", default=None, metavar="DIR", help="record a rosbag2 (MCAP) directory")
    p.add_argument("--metrics", default=None, metavar="FILE", help="metrics JSON (records a bag if needed)")
    p.add_argument("--duration", type=float, default=None, metavar="S")
    p.add_argument("--realtime", action="store_true", help="pace the plant on the wall clock")
    p.add_argument("--pace", type=float, default=1.0, metavar="F",
                   help="with --realtime: simulated seconds per wall second (default 1; e.g. 0.1 "
                        "exercises the deadlines on a machine too slow for 1)")
    p.add_argument("--sched", choices=("auto", "fifo", "batch", "nice", "none"), default="auto",
                   help="the nodes' CPU scheduling. auto (default): batch in lock-step, nice with "
                        "--realtime. nice (--realtime only): every node "
                        "but plant and recorder at nice +10. batch: every node but the plant "
                        "under Linux SCHED_BATCH (not preempted by the nodes it wakes; no "
                        "privilege needed), plus nice with --realtime. fifo (opt in, on a "
                        "machine dedicated to the run): Linux SCHED_FIFO, the plant at 60 above "
                        "the other nodes and the launcher at 55 (needs CAP_SYS_NICE, else nice; "
                        "see README). none: as started")
    p.add_argument("--compose", nargs="?", const="default", default=None, metavar="GROUPS",
                   help="run groups of nodes in one process each (one thread, one DDS participant: "
                        "messages between them stay in the process). Alone: the plant with the "
                        "control chain (plant+sensors+attitude_filter+velocity_filter+controller+"
                        "allocator) and the detection branch (observer+isolator+mode_switcher), "
                        "three processes with the recorder. GROUPS: groups separated by commas, "
                        "nodes by '+'; the recorder always runs alone")
    p.add_argument("--run-dir", default=None, help="per-node logs (default runs/launch-<time>)")
    p.add_argument("--quiet", action="store_true", help="do not stream the node logs")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help=SET_HELP + " (the nodes get a "
                   "copy of the config with it, in the run directory)")
    p.set_defaults(func=cmd_launch)
    p = sub.add_parser("analyze", help="metrics (and figures) from a recorded bag; a short summary on stderr")
    p.add_argument("bag")
    p.add_argument("--out", default=None, metavar="DIR", help="metrics.json, summary.txt and PNG figures")
    p.add_argument("--compare", default=None, metavar="BAG", help="a second bag (e.g. without reaction) for Fig. 6 "
                   "and the summary's comparison (its metrics: metrics_compare.json)")
    p.add_argument("--metrics", default=None, metavar="FILE")
    p.set_defaults(func=cmd_analyze)
    p = sub.add_parser("bench", help="benchmarks; prints one JSON object")
    p.add_argument("component", nargs="?", default="all",
                   help="plant, components, sim, ticks (where a sim tick's time goes), recorder, "
                        "launch or all (default)")
    p.add_argument("--repeat", type=int, default=3, metavar="N",
                   help="runs per case of sim and launch, in rounds; the median is reported, "
                        "with every run (default 3)")
    p.set_defaults(func=cmd_bench)
    p = sub.add_parser("filters", help="attitude/velocity filter accuracy and Monte Carlo NEES")
    p.add_argument("--scenario", default="config/scenarios/free_floating.yaml")
    p.add_argument("--seeds", default="20", help="N (1..N), A-B, or a comma list (default 20)")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="simulated seconds per run")
    p.add_argument("--skip", type=float, default=5.0, metavar="S", help="transient left out of the statistics")
    p.add_argument("--jobs", type=int, default=None, help="worker processes (default: CPU count)")
    p.add_argument("--out", default=None, metavar="FILE", help="full JSON incl. per-seed results")
    p.set_defaults(func=cmd_filters)
    p = sub.add_parser("calibrate", help="detection thresholds from contact-free bags")
    p.add_argument("bags", nargs="+", metavar="BAG")
    p.add_argument("--out", required=True, metavar="FILE", help="ROS 2 params file (observer.yaml overlay)")
    p.add_argument("--margin", type=float, default=1.5, help="threshold >= margin * max|r| (default 1.5)")
    p.add_argument("--n-sigma", type=float, default=6.0, help="threshold >= n_sigma * std (default 6)")
    p.add_argument("--skip", type=float, default=0.5, metavar="S", help="start-up transient left out [s]")
    p.add_argument("--link", default="link5", help="link for the smallest detectable force (default link5)")
    p.set_defaults(func=cmd_calibrate)
    p = sub.add_parser("sweep", help="long checks: false-alarms | isolation | delay | reaction")
    p.add_argument("kind", choices=["false-alarms", "isolation", "delay", "reaction"])
    p.add_argument("--scenarios", nargs="*", default=None, help="false-alarms: contact-free scenarios "
                   "(default contact_free_motion and contact_free_hold); delay: also collision_handling")
    p.add_argument("--delays", default="0,1,2,3", help="delay: time.actuation_delay_ticks values, a comma list "
                   "(default 0,1,2,3: the nominal loop's margin is 2)")
    p.add_argument("--seeds", default="10", help="false-alarms: N, A-B or a comma list (default 10)")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="false-alarms: seconds per run")
    p.add_argument("--contacts", type=int, default=None,
                   help="isolation, reaction: number of random contacts (default 50, 40)")
    p.add_argument("--seed", type=int, default=0, help="isolation, reaction: seed of the contact draw")
    p.add_argument("--latches", default="0,0.02,0.05,0.1,0.15", help="reaction: mode_switcher.escape_settle_time "
                   "values [s], a comma list (each contact runs once per value, and once without reaction)")
    p.add_argument("--obstacle", default="fixed", choices=["fixed", "drifting", "free"],
                   help="reaction: fixed (the arm's motion takes a link into it; default), drifting (it comes "
                        "at 2-6 cm/s to the robot at rest, anywhere on its body, and keeps its velocity) or "
                        "free (the same, a free-flying 2-20 kg sphere)")
    p.add_argument("--no-noise", action="store_true", help="isolation: sensor noise off (diagnosis)")
    p.add_argument("--jobs", type=int, default=None, help="worker processes (default: CPU count)")
    p.add_argument("--out", default=None, metavar="FILE", help="full JSON results")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help=SET_HELP.replace(
        "; recorded in the bag's metadata", ", for every run of the sweep"))
    p.set_defaults(func=cmd_sweep)
    p = sub.add_parser("replay", help="re-publish recorded topics on the graph")
    p.add_argument("bag")
    p.add_argument("--topics", nargs="+", default=None, metavar="T", help="topics to replay (default: all)")
    p.add_argument("--rate", type=float, default=1.0, help="speed factor of bag time (0: as fast as possible)")
    p.add_argument("--clock", action="store_true", help="also publish /clock from bag time")
    p.add_argument("--wait", type=float, default=5.0, metavar="S", help="wait this long for subscribers first")
    p.add_argument("--settle", type=float, default=1.0, metavar="S", help="then this long for the subscribers "
                   "to finish matching the replay's publishers (DDS discovery; samples sent before may be dropped)")
    p.add_argument("--sync", default=None, metavar="TOPIC", help="lock-step: wait for TOPIC stamped at each "
                   "instant before the next, re-sending until it comes (lossless replay into the nodes)")
    p.set_defaults(func=cmd_replay)
    p = sub.add_parser("echo", help="print a topic's messages (the suite's `ros2 topic echo`)")
    p.add_argument("topic", help="a topic of the suite, e.g. /observer/residual (README, Topics)")
    p.add_argument("--count", type=int, default=None, metavar="N", help="exit after N messages")
    p.add_argument("--timeout", type=float, default=None, metavar="S",
                   help="stop after S s of wall time; an error if fewer than N (or no) messages came")
    p.add_argument("--fields", nargs="+", default=None, metavar="F",
                   help="fields to print, dotted names or prefixes (e.g. m_ext_c alarm_active header.stamp)")
    p.add_argument("--json", action="store_true", help="one JSON object per message")
    p.set_defaults(func=cmd_echo)
    p = sub.add_parser("graph", help="the nodes on the ROS 2 graph and who publishes and subscribes each "
                       "topic of the suite, against the suite's wiring")
    p.add_argument("--wait", type=float, default=2.0, metavar="S", help="DDS discovery time first (default 2 s)")
    p.add_argument("--json", action="store_true", help="one JSON object")
    p.add_argument("--check", action="store_true", help="exit 1 if a node of the suite (but the recorder) is not seen")
    p.set_defaults(func=cmd_graph)
    p = sub.add_parser("recover", help="rebuild a bag whose recorder was killed (SIGKILL)")
    p.add_argument("bag")
    p.add_argument("--out", default=None, metavar="DIR", help="default: BAG_recovered")
    p.set_defaults(func=cmd_recover)
    p = sub.add_parser("node", help="run a node of the suite (or several in one process)")
    p.add_argument("names", nargs="+", metavar="NAME",
                   help="a node; several: one process, one thread (not the recorder)")
    p.add_argument("ros_args", nargs=argparse.REMAINDER)
    p.set_defaults(func=cmd_node)
    for name, sp in sub.choices.items():
        if name != "node":        # also after the command: spacebot sim --config DIR ...
            sp.add_argument("--config", default=argparse.SUPPRESS, help="config directory (default: the repo's config/)")
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ConfigError, FileNotFoundError, FileExistsError, ValueError, TimeoutError) as exc:
        print(f"spacebot {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"spacebot {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:       # stdout closed by the reader (e.g. `spacebot bench | head`)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())   # (no second error at exit)
        return 141


if __name__ == "__main__":
    sys.exit(main())
