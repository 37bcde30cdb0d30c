"""The driver of a graph run: its own rclpy node on the graph's domain.

It publishes the scenario's body twist on ``cmd_vel`` (TwistStamped) with the heading hold
of :class:`chugo_vehicle.eval.stages.Driver` (the core engine's driver, so both engines
command the same), listens to ``sim/scenario_status``, feeds the estimate and the ground
truth to an :class:`~chugo_vehicle.graph.alpha_error.AlphaErrorMonitor`, and calls services.
The driver looks at the vehicle (``sim/odom``); it is not part of the controller under test.
"""
from __future__ import annotations

import time

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.params import DRIVER_NODE, LOCKSTEP_CMD_PERIOD_S
from chugo_vehicle.eval.stages import Driver
from chugo_vehicle.graph.alpha_error import AlphaErrorMonitor

CMD_VEL_PERIOD_S = 0.05          # 20 Hz, well inside cmd_vel_timeout_s = 0.5 s
#: once the simulator runs: one cmd_vel per 50 ms of sim time (the generator waits for each)
CMD_VEL_SIM_PERIOD_NS = round(LOCKSTEP_CMD_PERIOD_S * 1e9)
CMD_VEL_STALL_S = 0.25           # no sample for this long (wall): repeat the last cmd_vel


class StopRun(Exception):
    """Raised from the spin loop once SIGINT or SIGTERM asked for a stop."""


class GraphDriver:
    """The run's own rclpy node: cmd_vel publisher, status listener, service client."""

    def __init__(self, domain_id: int, command, publish_cmd: bool, heading_gain: float = 0.0,
                 stop=None, answers: bool = False, hold_samples: bool = False):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticStatus
        from geometry_msgs.msg import TwistStamped
        from nav_msgs.msg import Odometry
        from rclpy.context import Context
        from rclpy.experimental import EventsExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from sensor_msgs.msg import JointState
        self.context = Context()
        # The caller's handlers (StopRequest) set a flag that spin() turns into StopRun, so a
        # stop always lands between two callbacks; rclpy's would raise KeyboardInterrupt
        # anywhere, also inside a destructor where Python swallows it.
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.stop = stop
        self.node = rclpy.create_node(DRIVER_NODE, context=self.context)
        # the events executor takes the driver's ~300 messages per simulated second at about
        # half the single-threaded executor's CPU (bench/results/loop_profile.md)
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.status = None
        self.values = {}
        self._clients = {}     # (type, name) -> client: discovered once for the graph's life
        self.node.create_subscription(DiagnosticStatus, 'sim/scenario_status',
                                      self._on_status, qos)
        # TwistStamped, stamped with the sample it was computed from (the reference
        # generator runs with use_stamped_cmd_vel and applies it from the next sample on).
        self._cmd_pub = self.node.create_publisher(TwistStamped, 'cmd_vel', qos)
        self._cmd_msg = TwistStamped()
        self._cmd_msg.header.frame_id = 'base_link'
        self._publish_cmd = publish_cmd
        self._heading_gain = heading_gain
        self._last_cmd = 0.0
        self.alpha = AlphaErrorMonitor()
        self.node.create_subscription(JointState, 'body_configuration',
                                      lambda m: self._on_configuration(m, False), qos)
        self.node.create_subscription(JointState, 'sim/body_configuration',
                                      lambda m: self._on_configuration(m, True), qos)
        # Once samples flow, commands go out on the simulator's samples, not on wall time,
        # so a lockstep run gets the same commands at the same samples whatever the
        # machine's speed (runs repeat and replay sample for sample).
        # ``hold_samples``: the simulator's sample 0 waits for this reader
        # (min_truth_subscribers), so a graph that starts the simulator with the control
        # nodes opens it (:meth:`release_samples`) once the rest of the graph is matched.
        self._odom_args = (Odometry, 'sim/odom', self._on_odom, qos)
        self._odom_sub = None
        if not hold_samples:
            self.release_samples()
        # ``answers``: listen to the controller's torques, so that the end of a recorded
        # episode waits for the answer to its last sample instead of a fixed time
        self.answers = answers
        if answers:
            self.node.create_subscription(JointState, 'wheel_effort_commands',
                                          self._on_answer, qos)
        self.new_episode(command)

    def release_samples(self) -> None:
        """Subscribe to ``sim/odom``: the last reader the simulator's first sample waits for."""
        if self._odom_sub is None:
            self._odom_sub = self.node.create_subscription(*self._odom_args)

    def new_episode(self, command) -> None:
        """Forget the last episode (status, α errors, heading, stamp); drive ``command``."""
        from builtin_interfaces.msg import Time
        self.status = None
        self.values = {}
        self.alpha.reset()
        self._driver = Driver(command, self._heading_gain, CMD_VEL_SIM_PERIOD_NS)
        self._last_odom_ns = None   # stamp of the newest sim/odom sample (None: none yet)
        self._answered_ns = None    # stamp of the newest wheel_effort_commands (answers)
        self.first_sample_at = None  # monotonic time the episode's first sim/odom came
        self._cmd_msg.header.stamp = Time()
        self._set_twist()
        self._last_cmd = 0.0

    def _set_twist(self) -> None:
        twist = self._cmd_msg.twist
        twist.linear.x, twist.linear.y = self._driver.linear[0], self._driver.linear[1]
        twist.angular.z = self._driver.angular[2]

    def prepare(self, services) -> None:
        """Create the clients of ``services`` ((type, name) pairs) now, for calls later.

        A new client waits for the discovery of its service (0.1-0.3 s here): created at the
        start of a live graph, they are matched while its first episode runs.
        """
        for srv_type, name in services:
            if (srv_type, name) not in self._clients:
                self._clients[srv_type, name] = self.node.create_client(srv_type, name)

    def call(self, srv_type, name: str, request, timeout_s: float = 10.0):
        """Call a service and return its response (ChugoError if none in time).

        The client is kept for the next call of the same service: a live graph calls the
        same services at every episode boundary, and a new client would wait for discovery.
        """
        client = self._clients.get((srv_type, name))
        if client is None:
            client = self._clients[srv_type, name] = self.node.create_client(srv_type, name)
        deadline = time.monotonic() + timeout_s
        while not client.service_is_ready():
            if time.monotonic() > deadline:
                raise ChugoError(f'service {name} not available')
            self.spin(0.05, until=client.service_is_ready)
        future = client.call_async(request)
        while not future.done():
            if time.monotonic() > deadline:
                raise ChugoError(f'service {name}: no answer within {timeout_s:g} s')
            self.spin(0.05, until=future.done)
        return future.result()

    def _on_configuration(self, msg, truth: bool) -> None:
        self.alpha.add((msg.header.stamp.sec, msg.header.stamp.nanosec), msg.name,
                       msg.position, truth)

    def alpha_error_summary(self) -> dict | None:
        """Return the α error of this episode so far (:meth:`AlphaErrorMonitor.summary`)."""
        return self.alpha.summary()

    def _on_odom(self, msg) -> None:
        # On the samples that cross a multiple of CMD_VEL_SIM_PERIOD_NS (never stamp 0, which
        # TwistStamped reads as "unstamped"); the simulator, told the same period, waits
        # for this command before the next sample, so every run applies it at the same one.
        o = msg.pose.pose.orientation
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if self._last_odom_ns is None:
            self.first_sample_at = time.monotonic()
        self._last_odom_ns = stamp_ns
        if self._driver.on_odom(stamp_ns, (o.x, o.y, o.z, o.w)) and self._publish_cmd:
            self._cmd_msg.header.stamp = msg.header.stamp
            self._set_twist()
            self._publish()

    def _on_answer(self, msg) -> None:
        self._answered_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec

    def answered(self, stamp_ns: int) -> bool:
        """Return whether a torque answer stamped ``stamp_ns`` or later has arrived."""
        return self._answered_ns is not None and self._answered_ns >= stamp_ns

    def _publish(self) -> None:
        self._cmd_pub.publish(self._cmd_msg)
        self._last_cmd = time.monotonic()

    def _on_status(self, msg) -> None:
        self.status = msg.message
        self.values = {kv.key: kv.value for kv in msg.values}

    def cmd_matched(self) -> int:
        """Return how many subscriptions our cmd_vel publisher is matched with."""
        return self._cmd_pub.get_subscription_count()

    def subscribers(self, topic: str) -> int:
        """Return how many subscriptions ``topic`` has in the graph."""
        return self.node.count_subscribers(topic)

    def reads(self, node_name: str, topic: str) -> bool:
        """Return whether node ``node_name`` has a subscription on ``topic`` (relative: /)."""
        name = topic if topic.startswith('/') else '/' + topic
        return any(info.node_name == node_name
                   for info in self.node.get_subscriptions_info_by_topic(name))

    def spin(self, seconds: float, until=None) -> None:
        """Process callbacks for ``seconds`` (or until ``until()``); keep cmd_vel alive.

        Before the first sample cmd_vel goes out at 20 Hz wall time (so the first reference
        already has it); afterwards on the samples that cross a multiple of 50 ms of sim
        time (:meth:`_on_odom`), and only when samples stall is the last command repeated
        unchanged.
        """
        end = time.monotonic() + seconds
        while True:
            if self.stop is not None and self.stop.requested:
                raise StopRun()
            now = time.monotonic()
            period = CMD_VEL_PERIOD_S if self._last_odom_ns is None else CMD_VEL_STALL_S
            if self._publish_cmd and now - self._last_cmd >= period:
                self._publish()  # before the first sample: stamp 0 = "now"
            if now >= end or (until is not None and until()):
                return
            self.executor.spin_once(timeout_sec=min(0.01, end - now))

    def close(self) -> None:
        """Publish a zero twist and shut the context down."""
        try:
            from geometry_msgs.msg import TwistStamped
            if self._publish_cmd:
                self._cmd_pub.publish(TwistStamped())
            self.executor.shutdown(timeout_sec=0.5)
            self.node.destroy_node()
        finally:
            import rclpy
            rclpy.try_shutdown(context=self.context)
