"""Table III's episodes spread over worker processes on the bus (``eval episodes --workers N / --fleet``).

A worker (``executive eval worker``) is a bus node of kind ``worker`` with one verb, ``run``: it
runs one episode (a scene seed, a task, a system) exactly as the single-process evaluation does
(:func:`.episode_run.run_job` on its own simulator, perception and planner, all on the worker's
private bus) and replies with the episode's record. The evaluator holds the queue of episodes and
drives every live worker from a thread of its own: a worker takes the next episode when it is free,
so a fast one takes more (work stealing). A worker whose liveliness token goes mid-episode loses
only that episode: it goes back to the front of the queue for the next free worker. Workers that
join later get episodes too. Every episode depends on its own scene seed only, so the table is the
single-process one whichever worker ran what (wall times aside).

``--workers N`` starts N workers on this machine, joined over a Unix socket in a directory only
this user may enter; ``--fleet`` takes also the workers that join from other hosts through the bus
options (``--listen``, ``--zenoh-config``; docs/design.md, "Evaluation on a fleet").
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import deque
from pathlib import Path
from typing import Any

from executive.bus import Client, LivelinessWatcher, NodeServer, alive_pattern, service_key
from executive.bus.rpc import ErrorKind
from executive.bus.session import BusConfigError, add_bus_arguments, build_config, network_config, owner_only_socket
from executive.plugins import Command

from .episode_outcomes import write_table3
from .episode_run import by_name, open_evaluation, progress_line, run_job, table3_scenes

__all__ = ["EpisodeWorker", "EvalWorker", "Fleet", "run_on_fleet"]

WORKER_KIND = "worker"
JOB_TIMEOUT_S = 3600.0  # one episode; the tree's own guard ends it long before
REMOTE_ERROR_TRIES = 2  # an episode that raises on this many workers ends the evaluation


class EpisodeWorker:
    """The worker's side: one evaluation (built from the settings of the first job, rebuilt when
    they change) and the targets of each scene it has seen."""

    def __init__(self) -> None:
        self.settings: dict[str, Any] | None = None
        self.robot = self.bus = None
        self.scenes: dict[int, Any] = {}
        self._rates: Path | None = None

    def run(self, job: dict[str, Any]) -> dict[str, Any]:
        settings = dict(job["settings"])
        if settings != self.settings:
            self._open(settings)
        seed, task, system = int(job["seed"]), str(job["task"]), str(job["system"])
        print(f"running scene {seed} {task} {system}", file=sys.stderr, flush=True)
        if seed not in self.scenes:
            found = list(table3_scenes(self.robot, [seed], by_name(self.settings)))
            self.scenes[seed] = found[0][1:] if found else None
        if self.scenes[seed] is None:  # an empty table: the run skips the scene
            return {"skipped": True}
        truth, chosen = self.scenes[seed]
        record = run_job(self.robot, self.bus, self.effective, seed, task, system, truth, chosen)
        return {"record": json.loads(json.dumps(record, default=str)), "privileged": list(self.bus.privileged),
                "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}

    def _open(self, settings: dict[str, Any]) -> None:
        self.close()
        effective = dict(settings)
        # the capability file travels as its text, so a worker on another host plans with the same rates
        rates = effective.pop("success_rates_text", None)
        if rates is not None:
            handle, name = tempfile.mkstemp(prefix="grasp_success_rates_", suffix=".json")
            with os.fdopen(handle, "w") as out:
                out.write(rates)
            self._rates = Path(name)
            effective["success_rates"] = name
        self.robot, self.bus = open_evaluation(effective)
        self.settings, self.effective = settings, effective

    def close(self) -> None:
        if self.bus is not None:
            self.bus.close()
            self.robot._robot.close()
        self.robot = self.bus = self.settings = None
        self.scenes = {}
        if self._rates is not None:
            self._rates.unlink(missing_ok=True)
            self._rates = None


class EvalWorker(Command):
    help = "serve Table III's episodes to `executive eval episodes --workers/--fleet` (one at a time)"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        add_bus_arguments(parser)
        parser.add_argument("--name", default=None, help="the worker's node name (default: episodes-<session id>)")
        parser.add_argument("--until-stdin-closes", action="store_true", help=argparse.SUPPRESS)
        parser.set_defaults(uses_bus=True)

    def run(self, args: argparse.Namespace) -> int:
        import zenoh

        try:
            config = network_config("eval worker", args.listen, args.connect, args.zenoh_config,
                                    lease_ms=None if args.lease is None else int(args.lease * 1000))
            session = zenoh.open(config)
        except (BusConfigError, zenoh.ZError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        worker = EpisodeWorker()
        name = args.name or f"episodes-{str(session.info.zid())[:12]}"
        stop = threading.Event()
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
        try:
            node = NodeServer(session, WORKER_KIND, name, args.namespace, args.prefix)
        except ValueError as exc:
            print(f"error: --name: {exc}", file=sys.stderr)
            session.close()
            return 2
        service = node.serve("run", worker.run, workers=1)
        node.announce()
        print(f"worker ready: {node.alive_key} (pid {os.getpid()})", file=sys.stderr, flush=True)
        if args.until_stdin_closes:  # started by an evaluator: end with it, even if it was killed
            threading.Thread(target=lambda: (sys.stdin.read(), stop.set()), daemon=True).start()
        try:
            stop.wait()
        finally:
            node.close(timeout_s=2.0)
            if not service.in_progress:  # else an episode still runs on the simulator: the exit ends both
                worker.close()
            session.close()
        return 0


class Fleet:
    """Hands ``jobs`` to the workers alive on ``session``'s bus, one episode per worker at a time."""

    def __init__(self, session, namespace: str, prefix: str, node_wait_s: float = 30.0, log=None) -> None:
        self.client = Client(session)
        self.namespace, self.prefix = namespace, prefix
        self.watcher = LivelinessWatcher(session, alive_pattern(namespace, prefix, kind=WORKER_KIND))
        self.node_wait_s = node_wait_s
        self.log = log or (lambda line: print(line, file=sys.stderr, flush=True))
        self.rerun = 0  # episodes a lost worker gave back
        self.workers_seen: set[str] = set()

    def run(self, jobs: list[dict[str, Any]], on_result) -> None:
        """Run every job; ``on_result(job, reply, worker)`` for each, on the worker's thread.

        A worker whose call ends without a reply (its node lost, not reachable, or no reply within
        the job's time) gives the job back and is not driven again until its token has gone and come
        back (a restarted worker). A job that raises on a worker goes to another one; on
        :data:`REMOTE_ERROR_TRIES` workers, it ends the run. Raises RuntimeError then, or when for
        ``node_wait_s`` no worker was busy while jobs were left."""
        queue = deque(jobs)
        done = threading.Condition()
        state: dict[str, Any] = {"finished": 0, "error": None, "last_problem": None}
        failed_on: dict[int, set[str]] = {}  # job index -> workers it raised on
        benched: dict[str, int] = {}  # worker -> its token's comeback count when it stopped answering
        driving: dict[str, threading.Thread] = {}

        def next_job(worker: str) -> dict[str, Any] | None:
            for job in queue:
                if worker not in failed_on.get(job["index"], ()):
                    queue.remove(job)
                    return job
            return None

        def usable(worker: str) -> bool:
            return worker not in benched or self.watcher.comeback_count(worker) > benched[worker]

        def drive(alive: str) -> None:
            plugin = alive.rsplit("/", 1)[1]
            key = service_key(WORKER_KIND, plugin, "run", self.namespace, self.prefix)
            job = None
            try:
                while True:
                    with done:
                        job = None if state["error"] else next_job(alive)
                        if job is None:
                            return
                    result = self.client.call_async(key, job, timeout_s=JOB_TIMEOUT_S, alive_key=alive).wait()
                    with done:
                        if state["error"]:
                            return
                        if result.ok:
                            on_result(job, result.value, plugin)
                            state["finished"] += 1
                            job = None
                        elif result.kind in (ErrorKind.NODE_LOST, ErrorKind.NO_SERVER, ErrorKind.TIMEOUT):
                            queue.appendleft(job)
                            job = None
                            self.rerun += 1
                            benched[alive] = self.watcher.comeback_count(alive)
                            state["last_problem"] = f"worker {plugin}: {result.kind}"
                            where = queue[0]
                            self.log(f"worker {plugin} lost ({result.kind}) during scene {where['seed']} {where['task']} "
                                     f"{where['system']}: the episode goes to the next free worker")
                            return
                        else:
                            tried = failed_on.setdefault(job["index"], set())
                            tried.add(alive)
                            state["last_problem"] = f"worker {plugin}: {result.message}"
                            if len(tried) >= REMOTE_ERROR_TRIES:
                                state["error"] = (f"scene {job['seed']} {job['task']} {job['system']} failed on "
                                                  f"{len(tried)} workers: {result.message}")
                            else:
                                queue.appendleft(job)
                                self.log(f"worker {plugin}: scene {job['seed']} {job['task']} {job['system']} "
                                         f"raised ({result.message}); another worker tries it")
                            job = None
                        done.notify_all()
            except Exception as exc:  # a bad reply or a failed write: the run ends, the episode is not lost
                with done:
                    if job is not None:
                        queue.appendleft(job)
                    state["error"] = state["error"] or f"worker {plugin}: {type(exc).__name__}: {exc}"
            finally:
                with done:
                    done.notify_all()

        idle_since = time.monotonic()
        try:
            with done:
                while state["finished"] < len(jobs) and not state["error"]:
                    for worker in sorted(self.watcher.alive()):
                        thread = driving.get(worker)
                        if (thread is None or not thread.is_alive()) and usable(worker) and \
                                any(worker not in failed_on.get(job["index"], ()) for job in queue):
                            self.workers_seen.add(worker)
                            driving[worker] = thread = threading.Thread(target=drive, args=(worker,), daemon=True,
                                                                        name=f"fleet {worker}")
                            thread.start()
                    if any(t.is_alive() for t in driving.values()):
                        idle_since = time.monotonic()
                    elif time.monotonic() - idle_since > self.node_wait_s:
                        why = f" (last: {state['last_problem']})" if state["last_problem"] else ""
                        raise RuntimeError(f"no worker on the bus could take an episode for {self.node_wait_s:g} s; "
                                           f"{len(jobs) - state['finished']} episodes not run{why}")
                    done.wait(0.2)
                if state["error"]:
                    raise RuntimeError(state["error"])
        finally:
            with done:
                state["error"] = state["error"] or "stopped"
                queue.clear()

    def close(self) -> None:
        self.watcher.close()
        self.client.close()


class LocalWorkers:
    """``count`` ``executive eval worker`` processes joined to the evaluator over a Unix socket in
    a fresh directory that only this user may enter; their logs go to ``log_dir``."""

    def __init__(self, count: int, log_dir: Path, namespace: str, prefix: str) -> None:
        self.directory, self.endpoint = owner_only_socket("executive-fleet-")
        self.count, self.log_dir, self.namespace, self.prefix = count, log_dir, namespace, prefix
        self.processes: list[subprocess.Popen] = []

    def start(self) -> None:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        for index in range(1, self.count + 1):
            log = open(self.log_dir / f"worker{index}.log", "w")
            argv = [sys.executable, "-m", "executive.cli", "eval", "worker", "--connect", self.endpoint,
                    "--namespace", self.namespace, "--prefix", self.prefix, "--name", f"local{index}",
                    "--until-stdin-closes"]
            self.processes.append(subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=log, stderr=log))
            log.close()

    def stop(self) -> None:
        for process in self.processes:
            if process.poll() is None:
                process.send_signal(signal.SIGTERM)
        for process in self.processes:
            try:
                process.wait(10)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
            if process.stdin is not None:
                process.stdin.close()
        shutil.rmtree(self.directory, ignore_errors=True)


def run_on_fleet(args: argparse.Namespace, settings: dict[str, Any], tasks: list[str], planners: list[str]) -> int:
    """``eval episodes --workers N / --fleet``: the run's episodes on workers; the same outputs as one process."""
    import zenoh

    if args.workers is not None and args.workers < 1:
        print("error: --workers must be at least 1", file=sys.stderr)
        return 2
    if args.step_reports and args.fleet:
        print("note: --step-reports: each worker writes its episodes' reports on its own host, under "
              f"{settings['step_reports']}", file=sys.stderr)
    settings = dict(settings, success_rates_text=Path(settings["success_rates"]).read_text())
    if args.workers and args.zenoh_config:
        # a config's TLS-only links and certificate-matched ACL would shut the local socket out
        print("error: --workers starts local workers on a private socket and takes no --zenoh-config; for "
              "workers under a config, start them with `executive eval worker --zenoh-config FILE` and use --fleet",
              file=sys.stderr)
        return 2
    local = LocalWorkers(args.workers, args.out / "workers", args.namespace, args.prefix) if args.workers else None
    try:
        if args.fleet:
            config = network_config("--fleet", args.listen, args.connect, args.zenoh_config,
                                    lease_ms=None if args.lease is None else int(args.lease * 1000))
            if local:
                endpoints = json.loads(config.get_json("listen/endpoints") or "[]")
                config.insert_json5("listen/endpoints", json.dumps([local.endpoint] + list(endpoints)))
        else:
            config = build_config(listen=[local.endpoint], connect=[], config_file=args.zenoh_config)
        session = zenoh.open(config)
    except (BusConfigError, zenoh.ZError) as exc:
        if local:
            local.stop()
        print(f"error: {exc}", file=sys.stderr)
        return 2
    jobs = [{"index": i, "seed": seed, "task": task, "system": system, "settings": settings}
            for i, (seed, task, system) in enumerate((seed, task, system) for seed in args.scene_seeds
                                                      for task in tasks for system in planners)]
    results: dict[int, dict] = {}
    privileged: set[str] = set()
    peak = [0.0]
    started = time.monotonic()

    def on_result(job: dict, reply: dict, worker: str) -> None:
        if reply.get("skipped"):
            results[job["index"]] = None
            return
        results[job["index"]] = reply["record"]
        privileged.update(reply["privileged"])
        peak[0] = max(peak[0], float(reply["peak_rss_mb"]))
        print(progress_line(time.monotonic() - started, reply["record"], f" ({worker})"), file=sys.stderr, flush=True)
        done = [results[i] for i in sorted(results) if results[i] is not None]
        (args.out / "episodes.json").write_text(json.dumps(done, indent=2, default=str))

    fleet = Fleet(session, args.namespace, args.prefix, node_wait_s=args.node_wait or 60.0)
    try:
        if local:
            local.start()
            print(f"started {local.count} workers on this machine (logs: {local.log_dir})", file=sys.stderr, flush=True)
        try:
            fleet.run(jobs, on_result)
        except RuntimeError as exc:
            print(f"error: {exc} (the finished episodes are in {args.out / 'episodes.json'})", file=sys.stderr)
            return 1
        episodes = [results[i] for i in sorted(results) if results[i] is not None]
        (args.out / "episodes.json").write_text(json.dumps(episodes, indent=2, default=str))
        write_table3(args, episodes, tasks, planners, time.monotonic() - started, sorted(privileged),
                     {name: tuple(pair) for name, pair in settings["systems"].items()}, peak_mb=peak[0],
                     fleet={"workers": sorted(w.rsplit("/", 1)[1] for w in fleet.workers_seen),
                            "episodes_run_again": fleet.rerun})
    finally:
        fleet.close()
        if local:
            local.stop()
        session.close()
    return 0
