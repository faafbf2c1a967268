"""The ``sim_ur5`` node: the robot side of the UR ROS 2 driver, played by :class:`pg_traj.sim_model.SimulatedUR5`.

Interfaces (those of Universal_Robots_ROS2_Driver, jazzy):

- subscribes ``/scaled_joint_trajectory_controller/joint_trajectory`` (``trajectory_msgs/JointTrajectory``):
  validated like the joint_trajectory_controller, then followed; a header stamp of 0 starts it at once;
- subscribes ``/forward_position_controller/commands`` (``std_msgs/Float64MultiArray``): six positions in
  controller joint order (``pg_core.robot.JOINT_NAMES``);
- publishes ``/joint_states`` (``sensor_msgs/JointState``, position rad and velocity rad/s by joint name,
  stamped with the node clock) once per control period;
- publishes ``~/refusals`` (``std_msgs/String``): the reason of every refused command (also logged);
- serves ``~/load_scene`` (``pg_msgs/LoadScene``): the design record whose object the arm then carries in
  MuJoCo (:class:`pg_sim.physics.twin.ObjectTwin`, the physics check's scene: the object on the floor where
  it was designed to stand, the printed gripper on the flange); an empty folder name unloads it. While an
  object is loaded, ``/pg/object_pose`` (``geometry_msgs/PoseStamped``, ``base_link``) gives its pose at
  :data:`OBJECT_POSE_RATE`, stamped with the time of the arm state it follows. Without one (no design yet, or
  ``sim.twin`` false) the node behaves as a kinematic arm alone.

The twin runs on a thread of its own, fed the flange poses of the ticks: MuJoCo's steps never delay the
arm's states, and when the machine is busy the object's poses come later (with their own stamps) rather than
the arm's.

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

import collections
import dataclasses
import math
import sys
import threading
import time
from pathlib import Path

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from trajectory_msgs.msg import JointTrajectory

from pg_core.params import ParamError
from pg_core.robot import BASE_FRAME, UR5, default_robot
from pg_core.transforms import matrix_to_pose
from pg_msgs.srv import LoadScene
from pg_pick.joint_trajectory import Verdict
from pg_pick.ur_interface import (
    JOINT_STATES_TOPIC,
    OBJECT_POSE_TOPIC,
    STREAM_TOPIC,
    TRAJECTORY_TOPIC,
    seconds,
    set_stamp,
    trajectory_points,
)
from pg_ros.node_params import declare_params
from pg_sim.physics.design import DesignError, load_design
from pg_sim.physics.twin import ObjectTwin
from pg_sim.ur5_model import JointStateSample, SimulatedUR5

REFUSALS_TOPIC = "~/refusals"
LOAD_SCENE_SERVICE = "~/load_scene"
MAX_CATCH_UP = 5.0  # s: the longest gap between two ticks that is integrated
OBJECT_POSE_RATE = 50.0  # Hz: /pg/object_pose while an object is loaded
TWIN_BACKLOG = 2000  # arm samples the twin may fall behind (16 s at 125 Hz) before the oldest are dropped


class SimUR5Node(Node):
    """Owns one SimulatedUR5, stepped and published by a tick thread and commanded from the executor's
    callbacks, one at a time under a lock."""

    def __init__(self, **kwargs) -> None:
        super().__init__("sim_ur5", **kwargs)
        params = declare_params(self, ("driver", "sim"))
        d = params.driver
        self.sim_params = params.sim
        robot = default_robot()
        self._twin_robot = UR5()  # the twin thread's own: Pinocchio's data is no place for two threads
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
        self.object_pub = self.create_publisher(PoseStamped, OBJECT_POSE_TOPIC, 10)
        self.create_service(LoadScene, LOAD_SCENE_SERVICE, self.on_load_scene)
        self._twin: ObjectTwin | None = None
        self._twin_lock = threading.Lock()  # the twin: its thread and the load service
        # (model time s, joint positions, ROS time ns) of each tick while an object is loaded
        self._twin_feed: collections.deque[tuple[float, np.ndarray, int]] = collections.deque(maxlen=TWIN_BACKLOG)
        self._twin_wake = threading.Event()
        self._twin_thread = threading.Thread(target=self._twin_loop, name="sim_ur5_twin", daemon=True)
        self._twin_thread.start()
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

    # --- the object's digital twin ---------------------------------------------------------------------

    def on_load_scene(self, request: LoadScene.Request, response: LoadScene.Response) -> LoadScene.Response:
        folder = request.record_dir.strip()
        if folder and not self.sim_params.twin:
            response.success, response.message = False, "sim.twin is off: the simulated arm carries no object"
            return response
        with self._lock:
            q, model_time = self.model.q.copy(), self.model.time
        started = time.perf_counter()
        with self._twin_lock:  # the twin thread waits meanwhile: the old object goes, the new one comes
            self._twin = None
            self._twin_feed.clear()
            if not folder:
                response.success, response.message = True, "no object loaded"
                return response
            try:
                design = load_design(Path(folder), self.sim_params, self._twin_robot)
            except DesignError as exc:
                response.success, response.message = False, f"cannot load {folder}: {exc}"
                self.get_logger().warn(response.message)
                return response
            twin = ObjectTwin(design, self._twin_robot.fk(q), model_time, self.sim_params)
            self._twin = twin
            self._publish_object(twin, self.get_clock().now().nanoseconds)
        response.success = True
        response.message = (
            f"object of {design.object_mass:.3f} kg from {folder} ({len(twin.sim.spec.carrier)} gripper parts, "
            f"{len(twin.sim.spec.free.parts)} object parts, built in {time.perf_counter() - started:.1f} s)"
        )
        self.get_logger().info(response.message)
        return response

    def _twin_loop(self) -> None:
        """Follow the ticks' flange poses with the twin, publishing the object's pose every
        1/:data:`OBJECT_POSE_RATE` s of the arm's time."""
        published_at = -math.inf
        while not self._closing.is_set():
            self._twin_wake.wait(timeout=0.1)
            self._twin_wake.clear()
            while self._twin_feed:
                model_time, q, stamp_ns = self._twin_feed.popleft()
                with self._twin_lock:
                    twin = self._twin
                    if twin is None:
                        break
                    twin.follow(self._twin_robot.fk(q), model_time)
                due = published_at + 1.0 / OBJECT_POSE_RATE
                if model_time >= due:
                    # On the rate's own schedule, not the tick that reached it (at 125 Hz ticks that would be
                    # every third tick, 41.7 Hz); one that fell a whole period behind starts again from now.
                    published_at = due if model_time - due < 1.0 / OBJECT_POSE_RATE else model_time
                    try:
                        self._publish_object(twin, stamp_ns)
                    except Exception:
                        if not self.context.ok():
                            return
                        raise

    def _publish_object(self, twin: ObjectTwin, stamp_ns: int) -> None:
        msg = PoseStamped()
        set_stamp(msg.header.stamp, stamp_ns)
        msg.header.frame_id = BASE_FRAME
        x, y, z, qx, qy, qz, qw = matrix_to_pose(twin.object_pose())
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = float(x), float(y), float(z)
        msg.pose.orientation.x, msg.pose.orientation.y = float(qx), float(qy)
        msg.pose.orientation.z, msg.pose.orientation.w = float(qz), float(qw)
        self.object_pub.publish(msg)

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
        self._twin_wake.set()
        self._twin_thread.join(timeout=2.0)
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
            if self._twin is not None:
                self._twin_feed.append((self.model.time, self.model.q.copy(), now_ns))
        if self._twin is not None:
            self._twin_wake.set()
        self.publish_state(sample, now_ns)

    def publish_state(self, sample: JointStateSample, stamp_ns: int) -> None:
        msg = JointState()
        set_stamp(msg.header.stamp, stamp_ns)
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
