"""Profile every process of one lockstep closed-loop episode (run on demand).

Runs ``chugo run step --controller proposed --profile climbing`` (the 0.09 m step, lockstep,
100 Hz control) and attaches ``py-spy record`` (sampling, ``--native``: the C/C++ frames of
rclpy, the message type support and PyBullet are seen too) to every process it starts and
to the ``chugo`` driver itself. Each process's samples are grouped (first matching rule from
the leaf up, :data:`GROUPS`): rclpy executor/wait, (de)serialization, publishing, our
callbacks, PyBullet stepping, PyBullet queries, friction model, ...; the CPU seconds of each
process and of each of its threads come from ``/proc`` (the DDS threads are not Python
threads, so py-spy does not see them: their CPU is listed as ``other threads``).

py-spy slows the processes it samples (it stops a process for each native stack), so the
CPU seconds here are a second, unprofiled run's by default (``--cpu-runs 1``); the shares
per group are the profiled run's.

Results: ``bench/results/loop_profile.md`` (and ``.json``). Run:
``nice -n 10 .venv/bin/python bench/profile_loop.py [--rate 100] [--no-native]``.
Needs ``py-spy`` (``.venv/bin/pip install py-spy``) and ptrace rights on the children.
"""
import argparse
from collections import defaultdict
import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile
import time

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
BIN = Path(sys.prefix) / 'bin'
RESULTS = REPO / 'bench' / 'results'
NAMES = ('vehicle_sim', 'sensor_bridge', 'body_estimator', 'reference_generator',
         'traction_controller', 'control_stack', 'bag_recorder', 'chugo')

#: Leaf frames of a thread that waits (py-spy's native mode samples them as active): not CPU.
IDLE_LEAVES = ('pthread_cond_timedwait', 'pthread_cond_wait', 'epoll_wait', 'sem_timedwait',
               'sem_clockwait', 'futex', 'nanosleep', 'clock_nanosleep', 'select', 'poll',
               'time.sleep', 'sleep (')
#: (group, substrings of a frame "function (file:line)"): the first group with a frame
#: anywhere in the stack names the sample. Order matters: a narrow thing comes before what
#: calls it (publishing inside a callback is publishing).
GROUPS = [
    ('start-up (imports, node construction, simulator build)',
     ['_find_and_load', 'exec_module', '__init__ (chugo_vehicle/nodes/', 'build_simulator',
      'PhysicsDirect::PhysicsDirect', 'rclpy.init', 'init (rclpy/__init__',
      'create_node', 'Node.__init__']),
    ('garbage collector', ['gc_collect_main']),
    ('friction model (sim/friction.py + its Bullet queries)',
     ['_update_friction', 'sim/friction.py']),
    ('PyBullet stepping', ['stepSimulation']),
    ('PyBullet queries for the sample (simulator._measure)', ['_measure (']),
    ('publishing (serialize + DDS write)', ['publish (', 'rcl_publish', 'rmw_publish',
                                            '_convert_from_py', 'DataWriterImpl::write']),
    ('taking (DDS read + deserialize)', ['take_message', 'rcl_take', 'rmw_take',
                                         '_convert_to_py', 'DataReaderImpl::read',
                                         'DataReaderImpl::take']),
    ('estimator core (core/estimator.py)', ['core/estimator.py']),
    ('kinematics core (core/kinematics.py)', ['core/kinematics.py']),
    ('controller core (core/pid, allocation, loads)', ['core/pid.py', 'core/allocation.py',
                                                       'core/loads.py']),
    ('numpy on small arrays (in our callbacks)', ['numpy/', '_multiarray_umath',
                                                  'ufunc_generic', 'PyArray_']),
    ('message objects (Python constructors, setters)', ['/msg/_', '/srv/_']),
    ('simulator Python (sim/, rest)', ['chugo_vehicle/sim/']),
    ('our node callbacks (nodes/, core/, rest)', ['chugo_vehicle/nodes/',
                                                  'chugo_vehicle/core/']),
    ('driver (cli/)', ['chugo_vehicle/cli/']),
    ('logging', ['rcutils_log', 'logging/', 'rcutils_logger']),
    ('rclpy executor / wait / timers', ['rclpy/executors.py', 'rclpy/experimental',
                                        'EventsExecutor', 'rcl_wait', 'wait_set',
                                        'spin_once', 'rclpy/timer', 'rclpy/node.py',
                                        'rclpy/time_source', '_rclpy_pybind11', 'librcl',
                                        'rclcpp']),
    ('DDS (Fast DDS in the main thread, rest)', ['eprosima', 'fastdds', 'fastrtps']),
]


def group_of(stack: list) -> str:
    """Return the group of one sampled stack (frames root → leaf); None if it waits."""
    # the innermost frames (a libc wait's own frame is often an unnamed address)
    if any(frame.startswith(IDLE_LEAVES) for frame in stack[-3:]):
        return None
    # The entry point's frames (script, main(), run_node) hold every sample: not a group.
    entry = ('main (', 'run_node (', 'run_nodes (', '<module> (')
    # The control stack's in-process delivery (nodes/_intra.py) calls the next node's
    # callback from inside ``publish``: its frames are hand-overs, not publishing.
    stack = [f for f in stack if (not f.startswith(entry) or '_find_and_load' in f)
             and 'nodes/_intra.py' not in f]
    for name, keys in GROUPS:
        if any(k in frame for frame in stack for k in keys):
            return name
    return 'other'


def read_raw(path: Path) -> dict:
    """Return group → samples of a py-spy ``raw`` file (``f1;f2;...;leaf count`` lines)."""
    groups = defaultdict(int)
    functions = defaultdict(int)
    idle = 0
    if not path.exists():
        return {'groups': {}, 'functions': {}, 'samples': 0, 'idle': 0}
    for line in path.read_text().splitlines():
        stack, _, count = line.rpartition(' ')
        if not count.isdigit():
            continue
        frames = stack.split(';')
        group = group_of(frames)
        if group is None:
            idle += int(count)
            continue
        groups[group] += int(count)
        functions[_own_frame(frames)] += int(count)
    return {'groups': dict(groups), 'functions': dict(functions),
            'samples': sum(groups.values()), 'idle': idle}


def _own_frame(frames: list) -> str:
    """Return the innermost Python frame of ours (or the leaf) as 'function (file)'."""
    for frame in reversed(frames):
        if 'chugo_vehicle/' in frame:
            head, _, where = frame.partition(' (')
            where = where.split('chugo_vehicle/')[-1].rsplit(':', 1)[0]
            return f'{head} ({where})'
    leaf = frames[-1]
    return leaf.split(' (')[0][:80]


def _cpu(pid: int) -> float:
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
    except (OSError, IndexError, ValueError):
        return float('nan')


def _threads(pid: int) -> dict:
    """Return thread name → CPU s (summed over threads of the same name)."""
    out = defaultdict(float)
    try:
        tasks = os.listdir(f'/proc/{pid}/task')
    except OSError:
        return {}
    for tid in tasks:
        try:
            raw = Path(f'/proc/{pid}/task/{tid}/stat').read_text()
        except OSError:
            continue
        name = raw[raw.index('(') + 1:raw.rindex(')')]
        fields = raw.rsplit(')', 1)[1].split()
        out['main' if tid == str(pid) else name] += \
            (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
    return dict(out)


def _name(pid: int):
    try:
        argv = Path(f'/proc/{pid}/cmdline').read_text().split('\0')
    except OSError:
        return None
    for arg in argv[:2]:
        base = arg.rsplit('/', 1)[-1]
        if base in NAMES:
            return base
        if base == 'stack_run.py':          # the driver, with the control stack
            return 'chugo'
    return None


def _children(pid: int) -> list:
    try:
        return [int(c) for c in Path(f'/proc/{pid}/task/{pid}/children').read_text().split()]
    except OSError:
        return []


def chugo_command(stack: bool, driver_events: bool = False) -> list:
    """Return the ``chugo`` command: the installed one, or through bench/stack_run.py."""
    if not (stack or driver_events):
        return [str(BIN / 'chugo')]
    return [sys.executable, str(REPO / 'bench' / 'stack_run.py')] + \
        (['--driver-events'] if driver_events else []) + ([] if stack else ['--four'])


def run_episode(env, tmp: Path, profile: bool, native: bool, rate: int, argv: list,
                stack: bool = False, driver_events: bool = False) -> dict:
    """Run one episode; return per process CPU s, threads and (if profiled) the samples."""
    summary = tmp / 'summary.json'
    cmd = chugo_command(stack, driver_events) + [
        'run', 'step', '--controller', 'proposed', '--profile', 'climbing', '--summary-json',
        str(summary), *argv]
    load_start = round(os.getloadavg()[0], 2)
    start = time.monotonic()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    pyspy = shutil.which('py-spy', path=str(BIN)) or shutil.which('py-spy')
    spies, names, cpu, threads = {}, {proc.pid: 'chugo'}, {}, {}

    def attach(pid, name):
        out = tmp / f'{name}_{pid}.txt'
        args = [pyspy, 'record', '--pid', str(pid), '--rate', str(rate), '--format', 'raw',
                '--output', str(out), '--threads']
        if native:
            args.append('--native')
        spies[pid] = (subprocess.Popen(args, stdout=subprocess.DEVNULL,
                                       stderr=subprocess.DEVNULL), out)

    if profile:
        attach(proc.pid, 'chugo')
    while proc.poll() is None:
        for child in [proc.pid] + _children(proc.pid):
            if child not in names:
                name = _name(child)
                if name is None or name == 'chugo':
                    continue            # not exec'd yet (still chugo's argv): look again
                names[child] = name
                if profile:
                    attach(child, name)
            value = _cpu(child)
            if value == value:
                cpu[child] = value
                threads[child] = _threads(child)
        time.sleep(0.05)
    stdout, stderr = proc.communicate()
    wall = time.monotonic() - start
    for spy, _ in spies.values():
        try:
            spy.wait(timeout=30)
        except subprocess.TimeoutExpired:
            spy.kill()
    result = json.loads(summary.read_text()) if summary.exists() else {}
    if isinstance(result, list):                 # --seeds: one summary per episode
        result = {'t_s': sum(float(r.get('t_s') or 0.0) for r in result),
                  'outcome': [r.get('outcome') for r in result]}
    by_name = defaultdict(lambda: {'cpu_s': 0.0, 'threads': defaultdict(float),
                                   'groups': defaultdict(int), 'functions': defaultdict(int),
                                   'samples': 0})
    for pid, name in names.items():
        entry = by_name[name]
        entry['cpu_s'] += cpu.get(pid, 0.0)
        for t, s in threads.get(pid, {}).items():
            entry['threads'][t] += s
        if pid in spies:
            raw = read_raw(spies[pid][1])
            entry['samples'] += raw['samples']
            for k, v in raw['groups'].items():
                entry['groups'][k] += v
            for k, v in raw['functions'].items():
                entry['functions'][k] += v
    return {'sim_s': float(result.get('t_s') or 0.0), 'outcome': result.get('outcome'),
            'wall_s': round(wall, 2), 'load_start': load_start,
            'load_end': round(os.getloadavg()[0], 2), 'returncode': proc.returncode,
            'line': stdout.strip().splitlines()[-1:] if stdout else stderr[-300:],
            'processes': {n: {'cpu_s': round(e['cpu_s'], 2),
                              'threads': {t: round(s, 2) for t, s in e['threads'].items()},
                              'groups': dict(e['groups']), 'samples': e['samples'],
                              'functions': dict(sorted(e['functions'].items(),
                                                       key=lambda kv: -kv[1])[:12])}
                          for n, e in by_name.items()}}


def write_markdown(out: dict, path: Path) -> None:
    """Write the per-process tables."""
    cpu_run = out['cpu_run']
    sim_s = cpu_run['sim_s'] or 1.0
    lines = ['# Lockstep loop profile', '',
             f'`{out["command"]}`: one `chugo run step --controller proposed --profile '
             f'climbing {" ".join(out.get("run_args", []))}` (lockstep, 100 Hz control) '
             'sampled by '
             f'py-spy at {out["rate_hz"]} Hz{" with native frames" if out["native"] else ""}'
             ' in every process; the CPU seconds come from a second, unprofiled run '
             f'(sim {cpu_run["sim_s"]:.2f} s, wall {cpu_run["wall_s"]} s with start-up, '
             f'load {cpu_run["load_start"]}→{cpu_run["load_end"]}); the profiled run: sim '
             f'{out["profiled_run"]["sim_s"]:.2f} s, wall {out["profiled_run"]["wall_s"]} s. '
             f'{out.get("code", "")}', '',
             'CPU s per process (whole run, start-up included) and per simulated second; '
             '"main" is the Python thread py-spy samples, the rest are DDS / rcl threads.', '',
             '| process | CPU s | CPU s / sim s | main thread | other threads |',
             '|---|---:|---:|---:|---|']
    procs = cpu_run['processes']
    for name in sorted(procs, key=lambda n: -procs[n]['cpu_s']):
        e = procs[name]
        main = e['threads'].get('main', 0.0)
        rest = ', '.join(f'{t} {s}' for t, s in sorted(e['threads'].items(),
                                                       key=lambda kv: -kv[1])
                         if t != 'main' and s >= 0.01)
        lines.append(f'| {name} | {e["cpu_s"]} | {e["cpu_s"] / sim_s:.3f} | {main:.2f} | '
                     f'{rest} |')
    lines += ['', 'Where the main thread spends its samples (profiled run; CPU s = the '
              "group's share × the unprofiled run's main-thread CPU s):", '']
    prof = out['profiled_run']['processes']
    for name in sorted(prof, key=lambda n: -procs.get(n, {'cpu_s': 0})['cpu_s']):
        e = prof[name]
        total = e['samples']
        if not total:
            continue
        main = procs.get(name, {}).get('threads', {}).get('main', 0.0)
        lines += [f'**{name}** ({total} samples)', '', '| group | % | CPU s |', '|---|---:|---:|']
        for group, n in sorted(e['groups'].items(), key=lambda kv: -kv[1]):
            if n / total >= 0.01:
                lines.append(f'| {group} | {100 * n / total:.1f} | {main * n / total:.2f} |')
        top = ', '.join(f'{f} {100 * n / total:.0f} %' for f, n in
                        list(e['functions'].items())[:6])
        lines += ['', f'top frames: {top}', '']
    path.write_text('\n'.join(lines) + '\n')


def main() -> int:
    """Profile one episode, time another, write the results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rate', type=int, default=100, help='py-spy samples per second')
    parser.add_argument('--no-native', action='store_true', help='Python frames only')
    parser.add_argument('--cpu-runs', type=int, default=1,
                        help='unprofiled runs for the CPU seconds (0: use the profiled run)')
    parser.add_argument('--output', default=str(RESULTS / 'loop_profile.json'))
    parser.add_argument('--code', default='', help='a note on the code measured')
    parser.add_argument('--stack', action='store_true',
                        help='the four control nodes in one control_stack process '
                        '(bench/stack_run.py)')
    parser.add_argument('--driver-events', action='store_true',
                        help="the driver's node on the events executor (bench/stack_run.py)")
    parser.add_argument('--no-spy', action='store_true',
                        help='no profile: only the CPU seconds per process (JSON output)')
    parser.add_argument('--markdown-only', action='store_true',
                        help='rewrite the .md from the --output JSON (no run)')
    parser.add_argument('--keep', metavar='DIR', help='keep the raw py-spy files here')
    parser.add_argument('run_args', nargs='*', help='more `chugo run` arguments (after --)')
    args = parser.parse_args()
    if args.markdown_only:
        out = json.loads(Path(args.output).read_text())
        write_markdown(out, Path(args.output).with_suffix('.md'))
        return 0
    from chugo_vehicle.ros_env import reserve_domain_id, ros_environment
    env = ros_environment(domain_id=reserve_domain_id())
    env['CHUGO_DOMAIN_ID'] = env['ROS_DOMAIN_ID']
    if args.no_spy:
        with tempfile.TemporaryDirectory() as tmp:
            cpu_run = run_episode(env, Path(tmp), False, False, args.rate, args.run_args,
                                  args.stack, args.driver_events)
        cpu_run['command'] = ' '.join(sys.argv)
        Path(args.output).write_text(json.dumps(cpu_run, indent=2) + '\n')
        print(json.dumps({n: e['cpu_s'] for n, e in cpu_run['processes'].items()}),
              cpu_run['sim_s'], cpu_run['wall_s'], cpu_run['load_start'], cpu_run['load_end'])
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        profiled = run_episode(env, Path(tmp), True, not args.no_native, args.rate,
                               args.run_args, args.stack, args.driver_events)
        if args.keep:
            shutil.copytree(tmp, args.keep, dirs_exist_ok=True)
    cpu_run = profiled
    for _ in range(args.cpu_runs):
        with tempfile.TemporaryDirectory() as tmp:
            cpu_run = run_episode(env, Path(tmp), False, False, args.rate, args.run_args,
                                  args.stack, args.driver_events)
    out = {'command': 'nice -n 10 .venv/bin/python bench/profile_loop.py '
                      + ' '.join(a if ' ' not in a else repr(a) for a in sys.argv[1:]),
           'rate_hz': args.rate, 'native': not args.no_native, 'code': args.code,
           'run_args': args.run_args,
           'profiled_run': profiled, 'cpu_run': dict(cpu_run)}
    output = Path(args.output)
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(json.dumps(out, indent=2) + '\n')
    write_markdown(out, output.with_suffix('.md'))
    print(output.with_suffix('.md').read_text())
    return 0


if __name__ == '__main__':
    sys.exit(main())
