"""Episodes on a live graph: what one is, waiting for its end, crossing to the next one.

The boundary between two episodes is explicit (docs/nodes.md, "Episodes on a live graph"):
the driver and every control node (``~/reset``) forget the episode, the recorder closes its
bag and goes on into the next one (``~/switch_bag``), the simulator gets the next episode's
parameters, and ``/vehicle_sim/reset_episode`` starts it. No process starts or stops at a
boundary, so no endpoint has to be discovered again. One graph runs episodes that differ
in scenario, heights, friction, profile and seed; the controller mode fixes the graph.
"""
from __future__ import annotations

from dataclasses import dataclass
import json
from pathlib import Path
import sys
import time

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.params import DRIVER_NODE
from chugo_vehicle.nodes._main import CONTROL_NODES

#: The wall time a switch of the recorder's bag may take (it writes the closing bag's summary).
SWITCH_TIMEOUT_S = 30.0
#: [s] wall: after the end status, the longest wait for the answer to the last sample, and
#: the margin after it (it reached the driver; the recorder, another reader, gets it alike)
LAST_ANSWER_WAIT_S = 1.0
LAST_ANSWER_MARGIN_S = 0.05
#: [s] wall: the fixed drain when the answers are not stamped (ros2_control interface)
DRAIN_S = 0.3
#: [s] wall: the recorder's stop, its wait for late streams (``complete_wait_s``) included
RECORDER_STOP_S = 20.0
#: What the control nodes publish (read by the recorder before the simulator's sample 0).
CONTROL_OUTPUTS = ('passive_joint_states', 'body_tilt', 'body_configuration',
                   'wheel_references', 'wheel_effort_commands')
#: [s] wall: the longest wait for the control nodes (and the recorder) to come up; a
#: simulator started with them waits this long and a margin for its readers
GRAPH_UP_S = 30.0
#: [s] wall: spin this long once the graph is matched (the simulator adds 0.3 s after its
#: own readers), so the control nodes' writers have matched the recorder's readers too
#: (with 0.2 s a loaded test run once lost the controller's first 15 answers from the bag)
GRAPH_SETTLE_S = 0.5
#: The simulator's value of an override that keeps the scenario's or the profile's own.
KEEP = -1.0


class EpisodeRefused(ChugoError):
    """The graph refused an episode; the graph goes on.

    The simulator refused its parameters or the reset, or the recorder its bag.
    """


@dataclass(frozen=True)
class Episode:
    """One episode: the scenario and its overrides (``None``: the scenario's or profile's).

    ``command``: the scenario's body twist (ẋ, ẏ, θ̇); ``bag``: where it is recorded.
    """

    scenario: str
    seed: int
    command: tuple
    profile: str | None = None
    height_m: float | None = None
    angle_deg: float | None = None
    mu_static: float | None = None
    mu_kinetic: float | None = None
    bag: Path | None = None

    def sim_parameters(self) -> dict:
        """Return every episode parameter of ``vehicle_sim`` for this episode.

        All of them, the unused overrides at their "keep" value, so nothing of the previous
        episode stays in effect.
        """
        def keep(value):
            return KEEP if value is None else float(value)
        out = {'scenario': self.scenario, 'seed': int(self.seed),
               'step_height_m': keep(self.height_m if self.scenario == 'step' else None),
               'slope_height_m': keep(self.height_m if self.scenario == 'slope' else None),
               'slope_angle_deg': keep(self.angle_deg),
               'wheel_mu_static': keep(self.mu_static),
               'wheel_mu_kinetic': keep(self.mu_kinetic)}
        if self.profile is not None:     # None: the node's own, never changed
            out['profile'] = self.profile
        return out


def outcome(status: str | None) -> tuple[str, str]:
    """Return (outcome, reason) of a scenario status text."""
    if not status:
        return 'error', 'no scenario status received'
    head, _, reason = status.partition(':')
    return head.strip(), reason.strip()


def wait_until(predicate, driver, supervisor, timeout_s: float, why: str) -> None:
    """Spin ``driver`` until ``predicate()``; ChugoError(``why``) on a timeout or a death."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if supervisor.exited():
            raise ChugoError(f'{why}: exited {supervisor.exited()}')
        if time.monotonic() > deadline:
            raise ChugoError(why)
        driver.spin(0.1, until=predicate)


def wait_for_end(driver, supervisor, start: float, timeout_s: float,
                 episode: str | None) -> None:
    """Spin until the scenario status (of ``episode``, if given) reports an end."""
    def ended() -> bool:
        current = episode is None or driver.values.get('episode', '0') == episode
        return current and driver.status is not None and outcome(driver.status)[0] != 'running'

    while True:
        driver.spin(0.1, until=ended)
        if ended():
            return
        result, _ = outcome(driver.status)
        dead = supervisor.exited()
        if dead:
            if 'vehicle_sim' in dead and driver.status and result != 'running':
                return
            raise ChugoError(f'process(es) exited early: {dead}')
        if time.monotonic() - start > timeout_s:
            raise ChugoError(f'no scenario end within --timeout {timeout_s:g} s')


def next_episode(driver, episode: Episode, recording: bool) -> None:
    """Cross the boundary to ``episode`` (docs/nodes.md, "Episodes on a live graph").

    The driver and every control node (``~/reset``) forget the episode, so no safety
    command of the old one follows (a late stamped command is dropped by the reference
    generator); the recorder (if ``recording``) closes its bag, with every message of the
    old episode, and goes on into ``episode.bag``; the simulator gets the episode's
    parameters. :class:`EpisodeRefused` if the recorder or the simulator
    refuses; the caller then calls ``/vehicle_sim/reset_episode``.
    """
    from std_srvs.srv import Trigger
    driver.new_episode(episode.command)
    for name in CONTROL_NODES:
        response = driver.call(Trigger, f'/{name}/reset', Trigger.Request())
        if not response.success:
            raise ChugoError(f'{name} did not reset: {response.message}')
    if recording:    # also before a refused episode: the old bag is closed in any case
        switch_bag(driver, episode.bag)
    refused = set_parameters(driver, 'vehicle_sim', episode.sim_parameters())
    if refused:
        raise EpisodeRefused(f'vehicle_sim refused the episode parameters: {refused}')


def set_parameters(driver, node: str, values: dict) -> str | None:
    """Set ``values`` on ``node`` (``/NODE/set_parameters``); return the first refusal, if any."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    request = SetParameters.Request(parameters=[
        Parameter(name, value=value).to_parameter_msg() for name, value in values.items()])
    results = driver.call(SetParameters, f'/{node}/set_parameters', request).results
    return next((r.reason for r in results if not r.successful), None)


def switch_bag(driver, bag: Path) -> None:
    """Close the recorder's bag and record into ``bag`` (``/bag_recorder/switch_bag``).

    The service answers once the old bag is complete (summary, ``metadata.yaml``);
    :class:`EpisodeRefused` with the recorder's reason if ``bag`` cannot be created (the
    recorder then records nothing until the next switch).
    """
    from std_srvs.srv import Trigger
    refused = set_parameters(driver, 'bag_recorder', {'output': str(bag)})
    if refused:
        raise EpisodeRefused(f'bag_recorder refused output {bag}: {refused}')
    response = driver.call(Trigger, '/bag_recorder/switch_bag', Trigger.Request(),
                           timeout_s=SWITCH_TIMEOUT_S)
    if not response.success:
        raise EpisodeRefused(f'bag_recorder: {response.message}')


def mark_bag_end(driver, stamp_ns: int) -> None:
    """Tell the recorder the open bag's last sample (``end_stamp_s``).

    Its next close (switch or stop) then waits for every stream to reach that sample
    (bag/stream_ends.py), even one whose tail the middleware has yet to repeat.
    """
    refused = set_parameters(driver, 'bag_recorder', {'end_stamp_s': stamp_ns * 1e-9})
    if refused:
        raise ChugoError(f'bag_recorder refused end_stamp_s: {refused}')


def boundary_services(recording: bool) -> list:
    """Return the (type, name) of the services :func:`next_episode` and the rest call."""
    from rcl_interfaces.srv import SetParameters
    from std_srvs.srv import Trigger
    services = [(Trigger, f'/{name}/reset') for name in CONTROL_NODES]
    services += [(SetParameters, '/vehicle_sim/set_parameters'),
                 (Trigger, '/vehicle_sim/reset_episode')]
    if recording:
        services += [(SetParameters, '/bag_recorder/set_parameters'),
                     (Trigger, '/bag_recorder/switch_bag')]
    return services


def reset_episode(driver) -> None:
    """Start the episode whose parameters are set (``/vehicle_sim/reset_episode``)."""
    from std_srvs.srv import Trigger
    response = driver.call(Trigger, '/vehicle_sim/reset_episode', Trigger.Request())
    if not response.success:
        raise EpisodeRefused(f'vehicle_sim refused the episode: {response.message}')


class EpisodeGraph:
    """One ``chugo run`` graph: the control nodes, a recorder, the simulator and the driver.

    ``args``: the ``chugo run`` namespace (controller, interface, timing, ``--record``,
    ``--no-cmd-vel``, ``--heading-gain``, ``--verbose``, ``--timeout``); ``stop``: the
    :class:`~chugo_vehicle.nodes._main.StopRequest` the driver's spin loop obeys.
    """

    def __init__(self, args, domain_id: int, stop):
        from chugo_vehicle.graph.supervisor import Supervisor
        self.args = args
        self.supervisor = Supervisor(domain_id, output='inherit' if args.verbose else None)
        self.stop_request = stop
        self.driver = None
        self.recording = False   # a recorder runs (and switches bags at the boundaries)
        # DDS readers of wheel_states in the control nodes: body_estimator and
        # traction_controller, or the one shared subscription of an in-process control stack
        self.wheel_readers = 2
        self.in_process = False  # a control stack whose internal topics never touch DDS
        self.recorders = 0       # 1 while a recorder runs: it reads what the simulator writes
        # --record-topics (relative names), None: the recorder's default, every contract topic
        self.record_topics = getattr(args, 'record_topics', None)
        self.started = time.monotonic()
        self.crossed = None      # (wall s of the last boundary, monotonic time it ended)

    def bring_up(self, first, episode: Episode, live: bool) -> bool:
        """Start the nodes for ``first`` (the first episode's namespace); return recording.

        In lockstep every process starts at once: the simulator's sample 0 waits until its
        readers are matched (and 0.3 s more), and the driver's ``sim/odom`` reader, one of
        them, comes only once the control nodes and the recorder are matched. So the
        simulator's imports, world and discovery overlap the control nodes' instead of
        following them. In realtime the simulator does not wait: it starts after them.
        """
        from chugo_vehicle.graph.commands import control_argv, sim_argv, stack_argv
        from chugo_vehicle.graph.driver import GraphDriver
        from chugo_vehicle.graph.supervisor import executable
        args = self.args
        together = not args.realtime
        self.driver = GraphDriver(self.supervisor.domain_id, episode.command,
                                  not args.no_cmd_vel, args.heading_gain, self.stop_request,
                                  answers=episode.bag is not None and
                                  args.interface == 'native', hold_samples=together)
        if getattr(args, 'control_stack', False):     # the four nodes in one process
            from chugo_vehicle.nodes.control_stack import in_process
            self.in_process = in_process()
            if self.in_process:      # ros2_control: the bridge writes wheel_states in-process
                self.wheel_readers = 0 if args.interface == 'ros2_control' else 1
            self.supervisor.start('control_stack', stack_argv(args))
        else:
            for name in CONTROL_NODES:
                self.supervisor.start(name, control_argv(args, name))
        if episode.bag is not None:
            if executable('bag_recorder') is None:
                print('chugo run: warning: bag_recorder is not installed; not recording',
                      file=sys.stderr)
            else:
                argv = ['--ros-args', '-p', 'use_sim_time:=true', '-p', f'output:={episode.bag}']
                if self.record_topics is not None:
                    argv += ['-p', f'topics:={json.dumps(list(self.record_topics))}',
                             '-p', 'synthesize_tf:=false']
                self.supervisor.start('bag_recorder', argv)
                self.recording = True
                self.recorders = 1      # sample 0 waits for it on every topic it records
        ros2_control = args.interface == 'ros2_control'
        n = self.wheel_readers + self._recorders_of('wheel_states')
        # analog_inputs: the sensor bridge and the recorder, so that no run starts before
        # both are matched; sim/odom and ground truth: this run's driver
        # a recorded graph keeps the simulator up after the end (stopped after the recorder),
        # so its writers can still repeat samples the recorder lacks
        sim = sim_argv(first, live or self.recording) + [
            '-p', f'min_subscribers:={1 if ros2_control else n}',
            '-p', f'min_analog_subscribers:='
                  f'{1 if ros2_control else 1 + self._recorders_of("analog_inputs")}',
            '-p', f'min_truth_subscribers:='
                  f'{1 + self._recorders_of("sim/odom", "sim/body_configuration")}',
            '-p', f'start_reader:={DRIVER_NODE}']
        if together:       # its wait for readers now covers the control nodes' start-up too
            self.supervisor.start('vehicle_sim', sim + [
                '-p', f'graph_wait_s:={GRAPH_UP_S + 10.0!r}'])
        self.wait_for_graph(settle_s=GRAPH_SETTLE_S)
        if together:
            self.driver.release_samples()
        else:
            self.supervisor.start('vehicle_sim', sim)
        if live:      # the services of every boundary, discovered during the first episode
            self.driver.prepare(boundary_services(self.recording))
        return self.recording

    def _recorders_of(self, *topics: str) -> int:
        """Return how many recorders read every one of ``topics`` (relative names)."""
        wanted = self.record_topics
        return self.recorders if wanted is None or all(t in wanted for t in topics) else 0

    def wait_for_graph(self, settle_s: float = GRAPH_SETTLE_S) -> None:
        """Wait until every reader of the simulator's first sample is matched.

        ``settle_s``: spin that long after, so new endpoints are matched both ways.
        """
        driver = self.driver
        n = self.wheel_readers + self._recorders_of('wheel_states')
        # what the simulator publishes: read by the bridge (and the recorder) natively, by
        # the bridge alone in ros2_control mode (which republishes wheel_states)
        raw_topic = 'joint_states' if self.args.interface == 'ros2_control' else 'analog_inputs'
        # the control nodes' outputs exist before sample 0: the recorder must read them all
        # (it subscribes once it sees a topic's publisher), or their first samples go unrecorded
        recorded = [t for t in CONTROL_OUTPUTS if self._recorders_of(t)]
        # the stack builds all four nodes before its shared wheel_states reader: that reader
        # matched, the internal readers (direct calls, no DDS endpoints) are there too
        internal = 0 if self.in_process else 1
        wait_until(lambda: driver.subscribers('wheel_states') >= n
                   and driver.subscribers(raw_topic) >= 1
                   and driver.subscribers('body_configuration') >= internal
                   and driver.subscribers('wheel_references') >= internal
                   # matched TwistStamped readers: the reference generator, and the
                   # recorder once it has switched from the contract's Twist to ours
                   and (self.args.no_cmd_vel or
                        driver.cmd_matched() >= 1 + self._recorders_of('cmd_vel'))
                   and all(driver.reads('bag_recorder', t) for t in recorded),
                   driver, self.supervisor, GRAPH_UP_S, 'the control nodes did not come up')
        driver.spin(settle_s)

    def begin(self, episode: Episode) -> None:
        """Cross to ``episode`` and start it (:class:`EpisodeRefused`: the graph goes on)."""
        start = time.monotonic()
        next_episode(self.driver, episode, self.recording)
        self.wait_for_graph(settle_s=0.0)    # the same endpoints: a check, no settling
        reset_episode(self.driver)
        self.crossed = (time.monotonic() - start, time.monotonic())

    def finish(self, episode: Episode, number: str | None, episode_start: float) -> dict:
        """Wait for the end of the current episode (``number``); return its results."""
        driver = self.driver
        wait_for_end(driver, self.supervisor, self.started, self.args.timeout, number)
        ended = time.monotonic()
        if self.recording:     # the last sample's answers reach the bag before it closes
            self.drain_answers()
        result, reason = outcome(driver.status)
        out = {'outcome': result, 'reason': reason, 'status': driver.status,
               **{k: driver.values.get(k) for k in
                  ('t_s', 'progress_m', 'missed_cycles', 'missed_cmd_vel',
                   'rejected_commands', 'profile', 'wheel_mu', 'steps')}}
        out['alpha_error'] = driver.alpha_error_summary()
        # where a live episode's wall time goes: the boundary before it, from the reset to
        # its first sample, the loop from that sample to the end status, the drain after it
        out['timing_s'] = {'drain': round(time.monotonic() - ended, 3)}
        if driver.first_sample_at is not None:
            out['timing_s']['loop'] = round(ended - driver.first_sample_at, 3)
        if self.crossed is not None:
            out['timing_s']['boundary'] = round(self.crossed[0], 3)
            if driver.first_sample_at is not None:
                out['timing_s']['first_sample'] = round(driver.first_sample_at -
                                                        self.crossed[1], 3)
            self.crossed = None
        out['wall_s'] = round(time.monotonic() - episode_start, 3)
        return out

    def drain_answers(self) -> None:
        """Spin until the answer to the episode's last sample is in (or a fixed time)."""
        driver = self.driver
        last = driver.values.get('stamp_ns')
        if not driver.answers or last is None:
            driver.spin(DRAIN_S)
            return
        driver.spin(LAST_ANSWER_WAIT_S, until=lambda: driver.answered(int(last)))
        driver.spin(LAST_ANSWER_MARGIN_S)
        try:
            mark_bag_end(driver, int(last))
        except ChugoError as exc:     # the bag closes as before, without the wait for tails
            print(f'chugo run: warning: {exc}', file=sys.stderr)

    def close(self) -> dict:
        """Stop every process, close the driver; return name → the last lines it wrote."""
        # the recorder first: before it closes its bag it waits for streams still on their
        # way (bag/stream_ends.py), which only writers that still run can complete
        first = self.supervisor.stop(timeout_s=RECORDER_STOP_S, names=('bag_recorder',))
        tails = {n: tail for n, (_, tail) in {**first, **self.supervisor.stop()}.items()}
        if self.driver is not None:
            self.driver.close()
        return tails
