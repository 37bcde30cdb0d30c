"""Benchmark the control loop: rate, latency, CPU, against bare rclpy relays (run on demand).

One run measures, on this machine:

1. real-time mode: the four controller nodes as separate processes fed by a sensor source at
   each rate (default 100, 200, 500 Hz, 30 s each): sample → torque latency from the stamps
   (p50, p99, max), achieved rate, missed cycles, CPU per node;
2. the floor: the same wheel_states messages through four bare relay processes, same
   executor and QoS, in the same run;
3. lockstep closed loop with the simulator on the 0.09 m step (`chugo run step`): simulated
   seconds per wall second;
4. the core alone: references and PID updates per second.

Results: ``bench/results/control_loop.json`` (stable shape, see the issue) and ``.md``.
Run: ``.venv/bin/python bench/control_loop.py [--seconds 30] [--rates 100 200 500]``.
"""
import argparse
import json
import os
from pathlib import Path
import platform
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from chugo_vehicle.core.kinematics import BodyConfiguration, Kinematics
from chugo_vehicle.core.pid import PidGains, WheelPid
from chugo_vehicle.core.vehicle import load_vehicle
from chugo_vehicle.graph.supervisor import stop_group
from chugo_vehicle.ros_env import reserve_domain_id, ros_environment

REPO = Path(__file__).resolve().parent.parent
RESULTS = REPO / 'bench' / 'results'
BIN = Path(sys.prefix) / 'bin'
NODES = ['sensor_bridge', 'body_estimator', 'reference_generator', 'traction_controller']
HELPER = str(REPO / 'bench' / 'loop_nodes.py')
#: What ``chugo run --realtime`` changes from config/controller.yaml (hardware timing).
REALTIME_OVERRIDES = {'traction_controller': ['-p', 'reference_wait_s:=0.02']}


def _cpu_seconds(pid: int) -> float:
    """Return user+system CPU seconds of a process (Linux /proc)."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
    except (OSError, IndexError, ValueError):
        return float('nan')


class Processes:
    """Start processes in their own groups; stop them all with SIGINT then SIGKILL."""

    def __init__(self, env):
        self.env = env
        self.procs = {}

    def start(self, name, argv):
        """Start one process."""
        self.procs[name] = subprocess.Popen(argv, env=self.env, stdout=subprocess.DEVNULL,
                                            stderr=subprocess.PIPE, start_new_session=True)

    def cpu(self) -> dict:
        """Return CPU seconds per process so far."""
        return {name: _cpu_seconds(p.pid) for name, p in self.procs.items()}

    def stop(self, names=None, timeout=10.0):
        """Stop the named processes (all by default)."""
        for name in names or list(self.procs):
            stop_group(self.procs.pop(name), timeout)


def _latency_stats(published, received, seconds) -> dict:
    """Return latency percentiles [ms], missed cycles and achieved rate."""
    first = {}
    for stamp, recv in received:
        first.setdefault(stamp, recv)
    lat = np.array([(first[s] - s) * 1e-6 for s in published if s in first])
    missed = sum(1 for s in published if s not in first)
    if lat.size == 0:
        return {'p50_ms': None, 'p99_ms': None, 'max_ms': None, 'missed_cycles': missed,
                'achieved_hz': 0.0}
    return {'p50_ms': round(float(np.percentile(lat, 50)), 3),
            'p99_ms': round(float(np.percentile(lat, 99)), 3),
            'max_ms': round(float(lat.max()), 3), 'missed_cycles': missed,
            'achieved_hz': round(len(lat) / seconds, 1)}


def _trim(published, warmup_s):
    """Drop the samples of the first warm-up seconds."""
    if not published:
        return published
    start = published[0] + int(warmup_s * 1e9)
    return [s for s in published if s >= start]


def node_args(name: str) -> list:
    """Return the real-time arguments of one control node (as ``chugo run --realtime``)."""
    args = ['--ros-args', '--params-file', str(REPO / 'config' / 'controller.yaml'),
            '-p', 'use_sim_time:=false']
    return args + REALTIME_OVERRIDES.get(name, [])


def load_average() -> float:
    """Return the 1-minute load average."""
    return round(os.getloadavg()[0], 2)


def stack_node_args() -> list:
    """Return the real-time arguments of the four nodes as one ``control_stack``."""
    args = ['--ros-args', '--params-file', str(REPO / 'config' / 'controller.yaml'),
            '-p', 'use_sim_time:=false']
    for name, extra in REALTIME_OVERRIDES.items():
        args += [item if item == '-p' else f'{name}:{item}' for item in extra]
    return args


def measure_rate(rate, seconds, executor, env, tmp, warmup=2.0, stack=False) -> dict:
    """Run the controller chain and the relay floor at one rate."""
    out = {'load_start': load_average()}
    # --- our four nodes (or the four in one control_stack process)
    procs = Processes(env)
    nodes = ['control_stack'] if stack else NODES
    if stack:
        procs.start('control_stack', [str(BIN / 'control_stack'), *stack_node_args()])
    else:
        for name in NODES:
            procs.start(name, [str(BIN / name), *node_args(name)])
    sink_out, src_out = tmp / f'sink_{rate}.json', tmp / f'src_{rate}.json'
    total = seconds + warmup + 3.0
    procs.start('sink', [sys.executable, HELPER, 'sink', '--executor', executor,
                         '--topics', 'wheel_effort_commands', 'wheel_references',
                         '--duration', str(total + 1.0), '--out', str(sink_out)])
    time.sleep(3.0)          # discovery
    cpu0 = procs.cpu()
    procs.start('source', [sys.executable, HELPER, 'source', '--rate', str(rate),
                           '--executor', executor, '--duration', str(seconds + warmup),
                           '--out', str(src_out)])
    procs.procs['source'].wait(timeout=seconds + warmup + 30)
    cpu1 = procs.cpu()
    time.sleep(0.5)
    procs.stop(['sink'])
    procs.stop()
    published = _trim(json.loads(src_out.read_text())['published'], warmup)
    received = json.loads(sink_out.read_text())['received']
    out.update(_latency_stats(published, received['wheel_effort_commands'], seconds))
    ref = _latency_stats(published, received['wheel_references'], seconds)
    out['reference_path_p50_ms'] = ref['p50_ms']
    out['reference_path_p99_ms'] = ref['p99_ms']
    wall = seconds + warmup
    out['cpu_percent'] = {n: round(100 * (cpu1.get(n, 0) - cpu0.get(n, 0)) / wall, 1)
                          for n in nodes}
    # --- the floor: four bare relays on the same messages
    procs = Processes(env)
    chain = ['wheel_states', 'relay_1', 'relay_2', 'relay_3', 'relay_4']
    for k in range(4):
        procs.start(f'relay_{k}', [sys.executable, HELPER, 'relay', '--index', str(k),
                                   '--input', chain[k], '--output', chain[k + 1],
                                   '--executor', executor])
    procs.start('sink', [sys.executable, HELPER, 'sink', '--executor', executor,
                         '--topics', 'relay_4', '--duration', str(total + 1.0),
                         '--out', str(sink_out)])
    time.sleep(3.0)
    procs.start('source', [sys.executable, HELPER, 'source', '--rate', str(rate),
                           '--executor', executor, '--duration', str(seconds + warmup),
                           '--out', str(src_out)])
    procs.procs['source'].wait(timeout=seconds + warmup + 30)
    time.sleep(0.5)
    procs.stop(['sink'])
    procs.stop()
    published = _trim(json.loads(src_out.read_text())['published'], warmup)
    floor = _latency_stats(published, json.loads(sink_out.read_text())['received']['relay_4'],
                           seconds)
    out['floor_p50_ms'] = floor['p50_ms']
    out['floor_p99_ms'] = floor['p99_ms']
    out['floor_missed_cycles'] = floor['missed_cycles']
    out['p99_over_floor'] = (round(out['p99_ms'] / floor['p99_ms'], 2)
                             if out['p99_ms'] and floor['p99_ms'] else None)
    out['load_end'] = load_average()
    return out


def measure_repeated(rate, repeats, seconds, executor, env, tmp, stack=False) -> dict:
    """Run :func:`measure_rate` ``repeats`` times; the first run's figures plus the medians.

    A p99 over 30 s rests on its 60 slowest cycles, and on this shared 2-core machine the
    ratio of two of them (chain / floor) moved between 0.9 and 1.7 from run to run; the
    median over repeats is the figure to quote.
    """
    runs = [measure_rate(rate, seconds, executor, env, tmp, stack=stack)
            for _ in range(repeats)]
    out = dict(runs[0])
    if repeats > 1:
        def median(key):
            values = [r[key] for r in runs if r.get(key) is not None]
            return round(statistics.median(values), 3) if values else None
        out['repeats'] = [{k: r.get(k) for k in ('load_start', 'p50_ms', 'p99_ms', 'max_ms',
                                                 'floor_p99_ms', 'p99_over_floor',
                                                 'missed_cycles')} for r in runs]
        out['p99_median_ms'] = median('p99_ms')
        out['floor_p99_median_ms'] = median('floor_p99_ms')
        out['p99_over_floor_median'] = median('p99_over_floor')
    return out


def _children(pid: int) -> list:
    """Return the pids of a process's direct children (Linux /proc)."""
    try:
        return [int(c) for c in
                Path(f'/proc/{pid}/task/{pid}/children').read_text().split()]
    except OSError:
        return []


def _comm(pid: int):
    """Return the node executable a child runs, or None (gone, or not exec'd yet)."""
    try:
        name = Path(f'/proc/{pid}/cmdline').read_text().split('\0')[1].rsplit('/', 1)[-1]
    except (OSError, IndexError):
        return None
    return None if name in ('chugo', 'stack_run.py', '') else name


def measure_lockstep(env, tmp, stack: bool = False, driver_events: bool = False) -> dict:
    """Time `chugo run step --profile climbing` in lockstep: simulated s per wall s.

    The loop's RTF is the simulated time over ``chugo run``'s own loop wall (its summary's
    ``timing_s.loop``: first sample to end status), i.e. start-up (process start, discovery,
    graph wait) and shutdown are excluded; the simulator's status messages stamped on
    arrival by a listener are the fallback. CPU seconds per child process are
    sampled while it runs, to show where the time goes.
    """
    domain = reserve_domain_id()  # held (lock file) so no other run shares it
    env = dict(env, CHUGO_DOMAIN_ID=str(domain), ROS_DOMAIN_ID=str(domain))
    summary_path, status_path = tmp / 'lockstep_summary.json', tmp / 'lockstep_status.json'
    listener = subprocess.Popen([sys.executable, HELPER, 'status', '--duration', '600',
                                 '--out', str(status_path)], env=env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                start_new_session=True)
    time.sleep(2.0)
    load_start = load_average()
    start = time.monotonic()
    chugo = [str(BIN / 'chugo')]
    if stack or driver_events:      # bench/stack_run.py: how cli/run.py would start them
        chugo = [sys.executable, str(REPO / 'bench' / 'stack_run.py')] + \
            (['--driver-events'] if driver_events else []) + ([] if stack else ['--four'])
    proc = subprocess.Popen([*chugo, 'run', 'step', '--controller', 'proposed',
                             '--profile', 'climbing', '--summary-json', str(summary_path)],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    cpu, names = {}, {}
    while proc.poll() is None:
        for child in _children(proc.pid):
            name = _comm(child)              # right after fork it is still chugo's argv
            if name:
                names[child] = name
            value = _cpu_seconds(child)
            if value == value:
                cpu[child] = value
        value = _cpu_seconds(proc.pid)
        if value == value:
            cpu[proc.pid], names[proc.pid] = value, 'chugo (driver)'
        time.sleep(0.2)
    stdout, _ = proc.communicate()
    wall = time.monotonic() - start
    load_end = load_average()
    stop_group(listener, 10.0)
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    statuses = json.loads(status_path.read_text())['status'] if status_path.exists() else []
    sim_s = summary.get('t_s')
    # the loop's wall: chugo run's own, from the first sample to the end status (the status
    # listener, a late joiner, saw only the last 0.13 s of a run at 5x real time)
    loop_s = (summary.get('timing_s') or {}).get('loop')
    rtf = round(float(sim_s) / loop_s, 2) if sim_s and loop_s else None
    if rtf is None and len(statuses) >= 2:
        (w0, t0), (w1, t1) = statuses[0], statuses[-1]
        rtf = round((t1 - t0) / max(w1 - w0, 1e-9), 2)
    cpu_by_name = {}
    for pid, seconds in cpu.items():
        name = names.get(pid, str(pid))
        cpu_by_name[name] = round(cpu_by_name.get(name, 0.0) + seconds, 2)
    return {'lockstep_rtf': rtf,
            'lockstep': {'rtf_loop': rtf,
                         'rtf_with_startup': round(float(sim_s) / wall, 2) if sim_s else None,
                         'sim_s': sim_s, 'wall_s_with_startup': round(wall, 2),
                         'loop_wall_s': loop_s if loop_s else (
                             round(statuses[-1][0] - statuses[0][0], 2)
                             if len(statuses) >= 2 else None),
                         'status_first_last': ([statuses[0][1], statuses[-1][1]]
                                               if statuses else None),
                         'status_count': len(statuses),
                         'cpu_s': cpu_by_name, 'outcome': summary.get('outcome'),
                         'missed_cycles': summary.get('missed_cycles'),
                         'line': stdout.strip().splitlines()[-1:] if stdout else [],
                         'returncode': proc.returncode, 'load_start': load_start,
                         'load_end': load_end}}


def measure_core(seconds=2.0) -> dict:
    """Return references/s and PID updates/s of the ROS-free core."""
    vehicle = load_vehicle(REPO / 'config' / 'vehicle.yaml')
    kin = Kinematics(vehicle)
    # Two configurations in turn, so Kinematics.inverse's last-q memo never answers.
    configurations = [BodyConfiguration(0.2, 0.1, 0.0, 0.5, 0.3),
                      BodyConfiguration(0.21, 0.1, 0.0, 0.5, 0.3)]
    twist = np.array([0.25, 0.0, 0.0])
    turn = [0]

    def reference():
        turn[0] ^= 1
        kin.wheel_references(twist, configurations[turn[0]])
    pid = WheelPid(7, PidGains(kp=0.5, ki=2.0, kd=0.0, torque_max_nm=4.0).validate())
    ref, meas = np.full(7, 3.7), np.full(7, 3.6)

    def rate(func):
        count, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            for _ in range(100):
                func()
            count += 100
        return count / (time.perf_counter() - t0)
    return {'references_per_s': round(rate(reference), 1),
            'pid_updates_per_s': round(rate(lambda: pid.update(ref, meas, 0.01)), 1)}


def _version(name: str):
    try:
        from importlib.metadata import version
        return version(name)
    except Exception:       # noqa: B902 - a missing version is not worth failing over
        return None


def _medians(r: dict) -> str:
    """Return the medians cell of one rate's row ('–' for a single measurement)."""
    if 'repeats' not in r:
        return '–'
    ratios = ', '.join(str(x.get('p99_over_floor')) for x in r['repeats'])
    return (f'{r["p99_median_ms"]} / {r["floor_p99_median_ms"]}, '
            f'{r["p99_over_floor_median"]} (each: {ratios})')


def write_markdown(results: dict, path: Path) -> None:
    """Write the Markdown summary of a results dict."""
    machine = results.get('machine', {})
    layout = 'in one control_stack process' if results.get('control_stack') else \
        'as four processes'
    lines = ['# Control-loop benchmark', '',
             f'executor: {results.get("executor")}, control nodes {layout}, '
             f'{results.get("seconds_per_rate"):g} s per '
             f'rate, {results.get("repeats", 1)} measurement(s) each; '
             f'{machine.get("cpus")} CPUs, 1-min load average '
             f'{machine.get("load_start")} at the start, {machine.get("load_end")} at the end; '
             f'real-time overrides {machine.get("realtime_overrides")}', '',
             'Latency = wheel_states stamp → wheel_effort_commands receipt (torque path); '
             'reference path = stamp → wheel_references receipt; floor = the same messages '
             'through four bare relays (same executor, QoS).', '',
             '| rate [Hz] | load | p50 [ms] | p99 [ms] | max [ms] | missed | achieved [Hz] | '
             'floor p50 / p99 [ms] | p99 / floor p99 | reference path p50 / p99 [ms] | '
             'CPU % per node | median of repeats: p99 / floor p99 [ms], ratio |',
             '|---:|---|---:|---:|---:|---:|---:|---|---:|---|---|---|']
    for rate, r in results['rates'].items():
        cpu = ', '.join(f'{k} {v}' for k, v in r['cpu_percent'].items())
        lines.append(f'| {rate} | {r.get("load_start")}→{r.get("load_end")} | {r["p50_ms"]} | '
                     f'{r["p99_ms"]} | {r["max_ms"]} | {r["missed_cycles"]} | '
                     f'{r["achieved_hz"]} | {r["floor_p50_ms"]} / {r["floor_p99_ms"]} | '
                     f'{r.get("p99_over_floor")} | {r["reference_path_p50_ms"]} / '
                     f'{r["reference_path_p99_ms"]} | {cpu} | {_medians(r)} |')
    lock = results.get('lockstep') or {}
    lines += ['', f'lockstep RTF (0.09 m step, climbing profile, 100 Hz control, loop only): '
              f'{results.get("lockstep_rtf")}; with start-up {lock.get("rtf_with_startup")} '
              f'(sim {lock.get("sim_s")} s, loop wall {lock.get("loop_wall_s")} s, total wall '
              f'{lock.get("wall_s_with_startup")} s, load {lock.get("load_start")}→'
              f'{lock.get("load_end")}); CPU s per process: {lock.get("cpu_s")}', '',
              f'core: {results["core"]}', '']
    path.write_text('\n'.join(lines))


def main() -> int:
    """Run every part and write the results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=30.0)
    parser.add_argument('--rates', type=int, nargs='*', default=[100, 200, 500])
    parser.add_argument('--executor', choices=['single', 'events'], default='events',
                        help="CHUGO_EXECUTOR of the nodes and the helpers' executor")
    parser.add_argument('--repeats', type=int, default=1,
                        help='measurements per rate; with more than one the medians are '
                        'added (p99_over_floor_median)')
    parser.add_argument('--skip-lockstep', action='store_true')
    parser.add_argument('--stack', action='store_true',
                        help='the four control nodes as one control_stack process (the '
                        'real-time chain, and the lockstep run through bench/stack_run.py)')
    parser.add_argument('--driver-events', action='store_true',
                        help="lockstep: chugo run's own node on the events executor")
    parser.add_argument('--output', default=str(RESULTS / 'control_loop.json'))
    args = parser.parse_args()
    env = ros_environment(domain_id=reserve_domain_id())
    env['CHUGO_EXECUTOR'] = args.executor
    load_start = load_average()
    results = {'rates': {}, 'lockstep_rtf': None, 'executor': args.executor,
               'seconds_per_rate': args.seconds, 'repeats': max(1, args.repeats),
               'control_stack': args.stack,
               'driver_events': args.driver_events}
    with tempfile.TemporaryDirectory() as tmp:
        for rate in args.rates:
            print(f'rate {rate} Hz ...', flush=True)
            results['rates'][str(rate)] = measure_repeated(
                rate, max(1, args.repeats), args.seconds, args.executor, env, Path(tmp),
                stack=args.stack)
            print(json.dumps(results['rates'][str(rate)]), flush=True)
    if not args.skip_lockstep:
        print('lockstep closed loop ...', flush=True)
        with tempfile.TemporaryDirectory() as tmp:
            results.update(measure_lockstep(env, Path(tmp), args.stack, args.driver_events))
            print(json.dumps(results['lockstep']), flush=True)
    results['core'] = measure_core()
    results['machine'] = {'cpus': os.cpu_count(), 'python': platform.python_version(),
                          'platform': platform.platform(), 'numpy': np.__version__,
                          'rclpy': _version('rclpy'), 'load_start': load_start,
                          'load_end': load_average(),
                          'realtime_overrides': REALTIME_OVERRIDES}
    output = Path(args.output)
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(json.dumps(results, indent=2) + '\n')
    write_markdown(results, output.with_suffix('.md'))
    print(json.dumps(results, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
