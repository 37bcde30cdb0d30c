"""Lockstep replay check: feed a recorded run's sensor topics back into the control nodes.

The four control nodes are started on a ROS domain of their own (as ``chugo run`` starts
them, on sim time), a recorder captures their outputs, and ``bag_player`` replays the
recorded sensor topics in lockstep on ``wheel_effort_commands``: each recorded command is a
sync point where the player waits for the live command with the same stamp. The live
``wheel_references`` and ``wheel_effort_commands`` are then compared with the recorded ones,
sample by sample. No rclpy here: the nodes run as processes.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
import subprocess
import tempfile
import time

from chugo_vehicle.bag.compare import compare_topic
from chugo_vehicle.bag.reader import open_bag
from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.params import allocation_for
from chugo_vehicle.graph.supervisor import Supervisor
from chugo_vehicle.nodes._main import CONTROL_NODES
from chugo_vehicle.paths import config_path
from chugo_vehicle.ros_env import release_domain_id, reserve_domain_id
INPUT_TOPICS = ('clock', 'wheel_states', 'analog_inputs', 'cmd_vel', 'robot_description',
                'sim/body_configuration')
OUTPUT_TOPICS = ('wheel_references', 'wheel_effort_commands', 'body_configuration',
                 'passive_joint_states', 'body_tilt', 'odom')
COMPARED = (('/wheel_references', 'velocity'), ('/wheel_effort_commands', 'effort'))


@dataclass(frozen=True)
class ReplayResult:
    """The comparison of every compared topic, and where the live outputs were recorded."""

    comparisons: tuple
    output: Path
    player_exit: int

    def within(self, tolerance: float) -> bool:
        """Return whether every recorded sample was reproduced within ``tolerance``."""
        return self.player_exit == 0 and all(
            c.matched > 0 and c.only_reference == 0 and c.max_abs_diff <= tolerance
            for c in self.comparisons)


def run_replay_check(bag, controller: str = 'proposed', output=None,
                     domain_id: int | None = None, timeout_s: float = 600.0,
                     answer_timeout_s: float = 2.0, sync_topics=('wheel_effort_commands',),
                     strict: bool = False, trigger: str = 'wheel_states',
                     log=None) -> ReplayResult:
    """Replay ``bag`` into freshly started control nodes; compare their outputs.

    ``domain_id`` None reserves a free domain (:func:`~chugo_vehicle.ros_env.reserve_domain_id`)
    for the replay, so nodes left over from earlier runs cannot feed it.
    """
    reference = open_bag(bag)
    missing = [t for t, _ in COMPARED if t not in reference.topics]
    if missing or '/wheel_states' not in reference.topics:
        raise ChugoError(f'{bag} lacks {", ".join(missing or ["/wheel_states"])}: '
                         'record the control path to replay it')
    inputs = [t for t in INPUT_TOPICS if f'/{t}' in reference.topics]
    if controller != 'oracle' and 'sim/body_configuration' in inputs:
        inputs.remove('sim/body_configuration')  # only the oracle model reads ground truth
    output = Path(output) if output else Path(tempfile.mkdtemp(prefix='replay_')) / 'live'
    cmd_vel = reference.topics.get('/cmd_vel')  # chugo run records TwistStamped commands
    stamped_cmd_vel = cmd_vel is not None and cmd_vel.type_name.endswith('TwistStamped')
    reserved = domain_id is None
    if reserved:
        domain_id = reserve_domain_id()
    params = str(config_path('controller.yaml'))
    graph = Supervisor(domain_id, output=log if log is not None else subprocess.DEVNULL)

    def start(name, *args):
        return graph.start(name, list(args))

    player_exit = 1
    try:
        for name in CONTROL_NODES:
            extra = ['-p', f'model:={controller}'] if name == 'reference_generator' else []
            if name == 'reference_generator' and stamped_cmd_vel:
                extra += ['-p', 'use_stamped_cmd_vel:=true']
            if name == 'traction_controller':
                extra += ['-p', f'allocation:={allocation_for(controller)}']
            start(name, '--ros-args', '--params-file', params, '-p', 'use_sim_time:=true',
                  *extra)
        start('bag_recorder', '--ros-args', '-p', f'output:={output}',
              '-p', f'topics:=[{", ".join(OUTPUT_TOPICS)}]', '-p', 'use_sim_time:=true')
        player = start('bag_player', '--ros-args', '-p', f'bag:={Path(bag).resolve()}',
                       '-p', f'topics:=[{", ".join(inputs)}]',
                       '-p', f'lockstep_topics:=[{", ".join(sync_topics)}]',
                       '-p', f'lockstep_strict:={str(bool(strict)).lower()}',
                       '-p', f"lockstep_trigger:={trigger or repr('')}",
                       '-p', f'lockstep_timeout_s:={float(answer_timeout_s)!r}',
                       '-p', 'delay_s:=2.0', '-p', 'min_subscribers:=1')
        deadline = time.monotonic() + timeout_s
        while player.poll() is None:
            if time.monotonic() > deadline:
                raise ChugoError(f'replay did not finish within {timeout_s:g} s')
            dead = [n for n in graph.exited() if n != 'bag_player']
            if dead:
                raise ChugoError(f'process(es) exited during the replay: {dead}')
            time.sleep(0.1)
        player_exit = player.returncode
        time.sleep(0.5)
        if graph.stop(timeout_s=15.0, names=('bag_recorder',))['bag_recorder'][0] != 0:
            raise ChugoError('the recorder of the live outputs failed')
    finally:
        graph.stop(timeout_s=15.0)
        if reserved:
            release_domain_id(domain_id)
    live = open_bag(output)
    comparisons = tuple(compare_topic(reference, live, topic, field)
                        for topic, field in COMPARED)
    return ReplayResult(comparisons=comparisons, output=output, player_exit=player_exit)


def format_result(result: ReplayResult) -> str:
    """Return a Markdown table of the comparison."""
    lines = ['| topic | field | matched | missing in replay | extra in replay | '
             'identical | max abs diff |', '|---|---|---|---|---|---|---|']
    for c in result.comparisons:
        lines.append(f'| {c.topic} | {c.field} | {c.matched} | {c.only_reference} | '
                     f'{c.only_candidate} | {c.identical} | {c.max_abs_diff:.3g} |')
    return '\n'.join(lines)
