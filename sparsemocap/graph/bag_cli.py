"""``sparsemocap bag record | play | info | recover``: MCAP recordings of the running graph.

``record`` joins the graph as a node with raw subscriptions (one per topic, or one
to everything with ``-a``, which also picks up topics that appear later) and writes
every message's bytes untouched: log time = receive time, publish time = the
message's header stamp (sensor time) when its type starts with a ``std_msgs/Header``.

``play`` republishes the recorded bytes on their topics (after ``--remap``) with the
recorded log-time spacing divided by ``--rate``; ``--lockstep`` instead waits after
each message until every node in the graph has received and processed everything
(the daemon's quiescence check), so a replay through the whole graph is
reproducible exactly.

A recording damaged inside its data (a chunk failing its CRC or decompression) is
named with the byte offset of the damage, never a traceback: ``play`` stops there
after what was good (exit 1, saying how many it played), ``info`` checks every chunk
and reports it (exit 1), ``recover`` copies every chunk that reads, before and after
the damage, and says what it skipped (exit 1).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from pathlib import Path

from sparsemocap.graph.cli import EXIT_NO_DAEMON, _sigterm_as_interrupt

__all__ = ["register", "play_schedule", "parse_remaps"]


def _err(msg: str) -> None:
    print(f"sparsemocap bag: error: {msg}", file=sys.stderr, flush=True)


def _stop_spinning_on_signals(node) -> None:
    """SIGINT/SIGTERM make ``node.spin()`` return at its next turn (within 0.5 s), between callbacks.

    A KeyboardInterrupt raised wherever the recorder happens to be (inside a write, a
    chunk flush or a discovery update) could leave the file or a socket half done; a
    second signal still interrupts at once, for a recorder that does not stop.
    """
    signalled = []

    def handler(signum, frame):
        if signalled:
            raise KeyboardInterrupt
        signalled.append(signum)
        node.request_shutdown()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, handler)


def play_schedule(log_times_ns, first_ns: int, rate: float) -> list[float]:
    """Seconds after the start of playback at which each message is due.

    Parameters
    ----------
    log_times_ns : sequence of int
        Recorded log times, ns.
    first_ns : int
        Log time that maps to playback time 0 (the first played message, after any start offset).
    rate : float
        Speed factor (> 0): 2 plays twice as fast.

    Returns
    -------
    list of float, s
    """
    return [max(0.0, (t - first_ns) / 1e9 / rate) for t in log_times_ns]


def parse_remaps(rules: list[str] | None) -> dict[str, str]:
    """``["/a:=/b", ...]`` -> ``{"/a": "/b"}``; a rule without ``:=`` is an error naming it."""
    out = {}
    for rule in rules or []:
        src, sep, dst = rule.partition(":=")
        if not sep or not src or not dst:
            raise ValueError(f"--remap expects 'from:=to', got {rule!r}")
        out[src] = dst
    return out


# -- info / recover ---------------------------------------------------------------------------
def _cmd_info(args) -> int:
    from sparsemocap.graph.bag import BagError, BagReader

    try:
        summary = BagReader(args.file).summary(check=not args.summary_only)
    except BagError as exc:
        _err(str(exc))
        return 1
    print(summary.format(), flush=True)
    if summary.damaged_chunks:
        _err(f"{args.file}: damaged: {summary.damaged_chunks} of {summary.chunk_count} chunks unreadable, "
             f"the first at {summary.damage}")
        return 1
    return 0


def _cmd_recover(args) -> int:
    from sparsemocap.graph.bag import BagError, recover_report

    src = Path(args.file)
    dst = Path(args.output) if args.output else src.with_name(src.stem + ".recovered.mcap")
    try:
        report = recover_report(src, dst)
    except BagError as exc:
        _err(str(exc))
        return 1
    print(report.format(), flush=True)
    if report.damaged:  # data were lost to bad bytes: say so, and fail a script that relies on it
        _err(report.left_out())
        return 1
    if report.left_out():
        print(f"note: {report.left_out()}", file=sys.stderr, flush=True)
    return 0


# -- record -----------------------------------------------------------------------------------
def _cmd_record(args) -> int:
    from sparsemocap.graph.args import NodeOptions
    from sparsemocap.graph.bag import BagError, BagWriter, header_stamp_ns
    from sparsemocap.graph.node import GraphError, Node

    if not args.all and not args.topics:
        _err("give the topics to record, or -a for all")
        return 2
    _sigterm_as_interrupt()
    try:
        bag = BagWriter(args.output, compression=args.compression, chunk_interval_s=args.chunk_interval)
    except BagError as exc:
        _err(str(exc))
        return 1
    node = None
    state = {"n": 0, "untyped": set(), "topics": set(), "refused": set()}
    try:
        node = Node(args.node_name or f"_bag_record_{os.getpid()}", options=NodeOptions(graph=args.graph))
        log = node.get_logger()

        def on_raw(topic, type_name, schema, data, recv_ns):
            if not type_name or not schema:
                if topic not in state["untyped"]:
                    state["untyped"].add(topic)
                    log.warning("topic '%s' has no known type; its messages are not recorded", topic)
                return
            try:
                bag.write(topic, (type_name, schema), data, recv_ns, header_stamp_ns(schema, data),
                          qos=node._topic_qos(topic))
            except BagError as exc:  # a topic whose type changed (a node restarted with another type)
                if topic not in state["refused"]:
                    state["refused"].add(topic)
                    log.warning("%s; those messages are not recorded", exc)
                return
            if topic not in state["topics"]:
                state["topics"].add(topic)
                print(f"recording {topic} ({type_name})", file=sys.stderr, flush=True)
            state["n"] += 1
            if args.max_messages and state["n"] >= args.max_messages:
                node.request_shutdown()

        depth = 10000  # reliable: a recorder should lose nothing it can keep up with
        if args.all:
            node.create_raw_subscription(None, on_raw, depth)
        for t in args.topics:
            node.create_raw_subscription(t, on_raw, depth)
        if args.chunk_interval:
            node.create_timer(args.chunk_interval, bag.flush)  # close chunks even when traffic stops
        if args.duration:
            node.create_timer(args.duration, node.request_shutdown)
        _stop_spinning_on_signals(node)
        print(f"recording to {args.output}: {'all topics' if args.all else ' '.join(args.topics)}", flush=True)
        node.spin()
    except KeyboardInterrupt:
        pass
    except GraphError as exc:
        _err(str(exc))
        return EXIT_NO_DAEMON
    finally:
        if node is not None:
            node.destroy_node()
        bag.close()
    print(f"recorded {state['n']} messages to {args.output}", file=sys.stderr, flush=True)
    return 0


# -- play -------------------------------------------------------------------------------------
class _Advertised:
    """What a publisher needs to advertise a recorded type: name, schema and its hash."""

    def __init__(self, type_name: str, schema_text: str):
        from sparsemocap.graph.messages import schema_hash

        self._type, self._schema_text, self._type_hash = type_name, schema_text, schema_hash(schema_text)
        self.__name__ = type_name


def _cmd_play(args) -> int:
    from sparsemocap.graph.args import NodeOptions
    from sparsemocap.graph.bag import BagDamaged, BagError, BagReader
    from sparsemocap.graph.node import GraphError, Node, TypeMismatchError

    if args.rate <= 0:
        _err(f"--rate must be > 0, got {args.rate}")
        return 2
    try:
        remaps = parse_remaps(args.remap)
        reader = BagReader(args.file)
    except (ValueError, BagError) as exc:
        _err(str(exc))
        return 2 if isinstance(exc, ValueError) else 1
    if not reader.complete:
        where = f" (byte {reader.scan_stop[0]}: {reader.scan_stop[1]})" if reader.scan_stop else ""
        print(f"warning: {args.file} is incomplete; playing up to its last complete chunk{where}", file=sys.stderr)
    s = reader.summary()
    if s.start_ns is None:
        print("nothing to play", file=sys.stderr)
        return 0
    # "--topics a b" or "--topics a,b" (one launch-file argument); empty entries mean every recorded topic
    wanted = {t for entry in args.topics or () for t in entry.replace(",", " ").split()} or None
    if wanted:
        unknown = sorted(wanted - set(s.topics))
        if unknown:
            _err(f"topic(s) {', '.join(unknown)} not in {args.file} (topics: {', '.join(sorted(s.topics))})")
            return 2
    start_ns = s.start_ns + int(args.start_offset * 1e9)
    _sigterm_as_interrupt()
    node = None
    played = 0
    stalls = 0
    damaged = False
    try:
        node = Node(args.node_name or f"_bag_play_{os.getpid()}", options=NodeOptions(graph=args.graph))
        pubs = {}
        for topic, info in s.topics.items():
            if wanted is not None and topic not in wanted:
                continue
            out = remaps.get(topic, topic)
            offered = reader.qos_of(topic)  # as recorded (rosbag2 offers the first one too)
            qos = offered[0] if offered else args.qos_depth
            pubs[topic] = node.create_publisher(_Advertised(info.type, reader.schema_of(info.type)), out, qos)
        if args.wait_for_subscribers > 0:
            deadline = time.monotonic() + args.wait_for_subscribers
            unheard = list(pubs.values())
            while unheard and time.monotonic() < deadline:
                node.spin_once(0.1)
                unheard = [p for p in unheard if not p.get_subscription_count()]
            if unheard:
                print(f"warning: no subscriber after {args.wait_for_subscribers:g} s on "
                      f"{', '.join(p.topic for p in unheard)}; playing anyway", file=sys.stderr, flush=True)
        print(f"playing {args.file}: {len(pubs)} topic(s){' in lock-step' if args.lockstep else f' at rate {args.rate:g}'}",
              flush=True)
        while True:
            t_begin = time.monotonic()
            for rec in reader.messages(topics=pubs.keys(), start_ns=start_ns):
                if not args.lockstep:
                    due = t_begin + play_schedule([rec.log_time_ns], start_ns, args.rate)[0]
                    while True:  # keep the node alive (heartbeats, registry) while waiting
                        wait = due - time.monotonic()
                        if wait <= 0:
                            break
                        node.spin_once(min(wait, 0.05))
                pubs[rec.topic].publish_raw(rec.data)
                played += 1
                if args.lockstep:
                    if not node.wait_for_quiescence(args.lockstep_timeout):
                        stalls += 1
                        print(f"warning: graph not quiet {args.lockstep_timeout:g} s after message {played} "
                              f"({rec.topic}): {getattr(node, 'last_quiescence_reason', '')}", file=sys.stderr, flush=True)
                else:
                    node.spin_once(0)
            if not args.loop:
                break
        if not args.lockstep:
            node.wait_for_quiescence(2.0)  # let the last messages leave before closing
    except KeyboardInterrupt:
        pass
    except BagDamaged as exc:  # everything before the damage was played
        _err(f"{exc}; stopped there after playing {played} of {s.message_count} messages")
        damaged = True
    except TypeMismatchError as exc:
        _err(str(exc))
        return 1
    except GraphError as exc:
        _err(str(exc))
        return EXIT_NO_DAEMON
    finally:
        if node is not None:
            node.destroy_node()
    print(f"played {played} messages", file=sys.stderr, flush=True)
    return 1 if stalls or damaged else 0


# -- registration -----------------------------------------------------------------------------
def _graph_opt(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    p.add_argument("--graph", default=None, help="graph address (ipc://DIR or tcp://HOST:PORT); "
                   "default $SPARSEMOCAP_GRAPH or the per-user IPC graph")
    p.add_argument("--node-name", default=None, help="node name in the graph (default: hidden, by pid)")
    return p


def register(subparsers) -> None:
    p = subparsers.add_parser("bag", help="record, play, inspect and recover MCAP recordings",
                              description="MCAP recordings of graph topics (CDR payloads, ros2msg schemas).")
    bs = p.add_subparsers(dest="bag_verb", metavar="VERB", required=True)

    r = _graph_opt(bs.add_parser("record", help="record topics of the running graph to an MCAP file",
                                 description="Record topics to a chunked, compressed MCAP file until Ctrl-C / SIGTERM. "
                                             "Log time = receive time; publish time = header stamp."))
    r.add_argument("topics", nargs="*", metavar="TOPIC")
    r.add_argument("-a", "--all", action="store_true", help="record every topic, including ones that appear later")
    r.add_argument("-o", "--output", required=True, help="output .mcap file (overwritten)")
    r.add_argument("--compression", choices=["zstd", "lz4", "none"], default="zstd")
    r.add_argument("--chunk-interval", type=float, default=1.0, metavar="S",
                   help="close a chunk at least every S seconds, the most a killed recorder loses (default 1)")
    r.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S seconds")
    r.add_argument("--max-messages", type=int, default=None, metavar="N", help="stop after N messages")
    r.set_defaults(func=_cmd_record)

    pl = _graph_opt(bs.add_parser("play", help="publish a recording into the running graph",
                                  description="Republish recorded messages with their recorded timing "
                                              "(or in lock-step with the graph)."))
    pl.add_argument("file")
    pl.add_argument("--rate", type=float, default=1.0, help="speed factor (default 1)")
    pl.add_argument("--loop", action="store_true", help="start again at the end")
    pl.add_argument("--start-offset", type=float, default=0.0, metavar="S", help="skip the first S seconds")
    pl.add_argument("--topics", nargs="+", default=None, metavar="TOPIC", help="only these recorded topics (separated by spaces or commas; '' = every topic)")
    pl.add_argument("--remap", action="append", default=[], metavar="FROM:=TO", help="publish topic FROM as TO")
    pl.add_argument("--lockstep", action="store_true",
                    help="after each message wait until every node has processed everything (reproducible)")
    pl.add_argument("--wait-for-subscribers", type=float, default=0.0, metavar="S",
                    help="first wait up to S seconds until every played topic has a subscriber "
                         "(for a graph that is still starting)")
    pl.add_argument("--lockstep-timeout", type=float, default=10.0, metavar="S", help=argparse.SUPPRESS)
    pl.add_argument("--qos-depth", type=int, default=10, help=argparse.SUPPRESS)
    pl.set_defaults(func=_cmd_play)

    i = bs.add_parser("info", help="summarise a recording",
                      description="Print topics, types, counts and times, and check every chunk (decompression "
                                  "and CRC): a damaged recording is reported, exit status 1.")
    i.add_argument("file")
    i.add_argument("--summary-only", action="store_true",
                   help="read the summary section alone (fast on a huge file; damaged chunks go unnoticed)")
    i.set_defaults(func=_cmd_info)

    rc = bs.add_parser("recover", help="rewrite a truncated or damaged recording as a complete file",
                       description="Copy every chunk that reads and passes its CRC, up to the last complete one, "
                                   "into a new, complete file: damaged chunks are skipped and the copy goes on "
                                   "after them. Says what was left out; exit status 1 if damage made it skip data.")
    rc.add_argument("file")
    rc.add_argument("-o", "--output", default=None, help="output file (default FILE.recovered.mcap)")
    rc.set_defaults(func=_cmd_recover)
