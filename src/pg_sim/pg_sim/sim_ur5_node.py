"""The ``sim_ur5`` node: the robot side of the UR ROS 2 driver, played by :class:`pg_traj.sim_model.SimulatedUR5`.

Interfaces (those of Universal_Robots_ROS2_Driver, jazzy):

- subscribes ``/scaled_joint_trajectory_controller/joint_trajectory`` (``trajectory_msgs/JointTrajectory``):
  validated like the joint_trajectory_controller, then followed; a header stamp of 0 starts it at once;
- subscribes ``/forward_position_controller/commands`` (``std_msgs/Float64MultiArray``): six positions in
  controller joint order (``pg_core.robot.JOINT_NAMES``);
- publishes ``/joint_states`` (``sensor_msgs/JointState``, position rad and velocity rad/s by joint name,
  stamped with the node clock) once per control period;
- publishes ``~/refusals`` (``std_msgs/String``): the reason of every refused command (also logged).

The model is stepped at ``driver.control_rate`` by the wall time that passed since the last tick (in steps
of at most one period), so the simulated arm keeps real time when this process is scheduled late, as a real
arm does not wait for its state publisher; only a gap longer than ``MAX_CATCH_UP`` (the process was stopped)
is cut short. The ticks come from a thread of their own that sleeps to the next period's deadline, not from
an executor timer: each of the executor's cycles rebuilds and waits on the node's whole wait set, which cost
about as much CPU as the step and the publish together (the idle sim at 125 Hz: 17 % of a core on these
machines with the timer, 10 % without; ``bench/bench_driver.py --sections idle``), and the sim runs beside
the design's workers for the whole design. The executor serves the command subscriptions; a lock keeps the
two threads out of the model at once. Parameters (the params YAML): ``driver.control_rate``,
``driver.sim_max_acceleration`` (rad/s², the arm's own limit), ``driver.sim_latency`` (s), ``driver.sim_noise``
(rad) and ``driver.sim_initial_joints`` (rad; by default tool0 10 cm behind and
above the grasp pose). Position and velocity limits are the URDF's.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import threading
import time

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from trajectory_msgs.msg import JointTrajectory

from pg_core.params import ParamError
from pg_core.robot import default_robot
from pg_pick.joint_trajectory import Verdict
from pg_pick.ur_interface import JOINT_STATES_TOPIC, STREAM_TOPIC, TRAJECTORY_TOPIC, seconds, trajectory_points
from pg_ros.node_params import declare_params
from pg_sim.ur5_model import JointStateSample, SimulatedUR5

REFUSALS_TOPIC = "~/refusals"
MAX_CATCH_UP = 5.0  # s: the longest gap between two ticks that is integrated


class SimUR5Node(Node):
    """Owns one SimulatedUR5, stepped and published by a tick thread and commanded from the executor's
    callbacks, one at a time under a lock."""

    def __init__(self, **kwargs) -> None:
        super().__init__("sim_ur5", **kwargs)
        params = declare_params(self, ("driver",))
        d = params.driver
        robot = default_robot()
        # The arm's own acceleration limit lies above the planner's (a UR5's joints manage more than the
        # 5 rad/s² ur_moveit_config plans with): that headroom lets it catch up with a streamed command that
        # came a period late; with none, every late command would leave it lagging for the rest of the move.
        arm = dataclasses.replace(d, max_acceleration=d.sim_max_acceleration)
        self.model = SimulatedUR5.from_params(
            arm, robot, np.array(d.sim_initial_joints), latency=d.sim_latency, noise=d.sim_noise
        )
        self.period = 1.0 / d.control_rate
        self.state_pub = self.create_publisher(JointState, JOINT_STATES_TOPIC, 10)
        self.refusal_pub = self.create_publisher(String, REFUSALS_TOPIC, 10)
        self.create_subscription(JointTrajectory, TRAJECTORY_TOPIC, self.on_trajectory, 10)
        # Deep enough to keep every command of a stream through a scheduling hiccup of this process: a
        # dropped one would make the next look like a jump of several periods (refused as too fast).
        self.create_subscription(Float64MultiArray, STREAM_TOPIC, self.on_stream, 100)
        self._tick_ns = self.get_clock().now().nanoseconds  # ROS time of the last tick
        self._lock = threading.Lock()  # the model: the command callbacks and the tick thread
        self._closing = threading.Event()
        self._ticker = threading.Thread(target=self._tick_loop, name="sim_ur5_tick", daemon=True)
        self._ticker.start()
        self.get_logger().info(
            f"simulated UR5 at {d.control_rate:g} Hz, latency {d.sim_latency:g} s, noise {d.sim_noise:g} rad, "
            f"start {np.round(self.model.q, 4).tolist()}"
        )

    # --- commands ---------------------------------------------------------------------------------------

    def on_trajectory(self, msg: JointTrajectory) -> None:
        stamp = seconds(msg.header.stamp)
        points = trajectory_points(msg)
        with self._lock:
            if stamp != 0.0:  # ROS time → model time: the model's time is that of the last tick
                stamp = self.model.time + stamp - self._tick_ns * 1e-9
            verdict = self.model.command_trajectory(list(msg.joint_names), points, stamp=stamp)
        self._report(verdict, f"trajectory of {len(msg.points)} points")

    def on_stream(self, msg: Float64MultiArray) -> None:
        with self._lock:
            verdict = self.model.command_positions(list(msg.data))
        self._report(verdict, "position command")

    def _report(self, verdict: Verdict, what: str) -> None:
        if verdict:
            return
        self.get_logger().warn(f"{what} refused: {verdict.reason}")
        self.refusal_pub.publish(String(data=verdict.reason))

    # --- integration and state --------------------------------------------------------------------------

    def _tick_loop(self) -> None:
        """Tick at every period's deadline (monotonic); a tick that comes late moves the next deadlines on
        rather than firing the missed ones back to back (on_tick integrates the whole gap anyway)."""
        deadline = time.monotonic()
        while not self._closing.is_set():
            deadline += self.period
            delay = deadline - time.monotonic()
            if delay > 0:
                time.sleep(delay)  # cheaper than an Event's timed wait; closing is checked a period later
            else:
                deadline = time.monotonic()
            try:
                self.on_tick()
            except Exception:
                if not self.context.ok():  # shutting down: the publisher went with the context
                    return
                raise

    def destroy_node(self) -> None:
        self._closing.set()
        self._ticker.join(timeout=2.0)
        super().destroy_node()

    def on_tick(self) -> None:
        # One clock reading for both the step and the stamp: with two, a state's stamp and the time the model
        # integrated could differ by whatever passed between the readings, and a velocity change within the
        # acceleration limit would look like one above it to whoever differentiates the stamped states.
        with self._lock:
            now_ns = self.get_clock().now().nanoseconds
            gap = min(max((now_ns - self._tick_ns) * 1e-9, 1e-6), MAX_CATCH_UP)
            self._tick_ns = now_ns
            steps = max(1, math.ceil(gap / self.period - 1e-6))
            for _ in range(steps):
                self.model.step(max(gap, 1e-6) / steps)
            sample = self.model.joint_state()
        self.publish_state(sample, now_ns)

    def publish_state(self, sample: JointStateSample, stamp_ns: int) -> None:
        msg = JointState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        msg.name = list(sample.name)
        msg.position = [float(v) for v in sample.position]
        msg.velocity = [float(v) for v in sample.velocity]
        self.state_pub.publish(msg)


def main(argv: list[str] | None = None) -> int:
    """Like :func:`pg_ros.stage_server.run_node`, on a single-threaded executor: the node serves no action,
    and rclpy's multi-threaded executor costs several times more CPU per callback at 125–500 Hz."""
    rclpy.init(args=argv if argv is not None else sys.argv)
    node = None
    try:
        node = SimUR5Node()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except ParamError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
