"""action_generator: the AG as a node. The TG's two paths in, the full body and object motion out.

In: object_path + human_path + window_conditions, one set a window, paired by the header stamp and the
window's start frame (:mod:`msg_adapters.window_conditions`): the body is filled in under exactly the
conditions the trajectory generator planned that window with (object, instruction, start state, goal),
never this node's own copy of the condition topics, which it still checks (a bad one is refused like in
the trajectory generator). A path pair without its conditions, an object mesh this node never received,
or a continued window of a long sequence that does not start where this node's motion is, is refused
(one log line, ``rejected/window_conditions`` in diagnostics). Out, all with the goal's header: joint_trajectory (JointTrajectory, ``<joint>_rx/_ry/_rz``
axis-angles at 30 Hz), body_trajectory (MultiDOFJointTrajectory: ``object`` then the 24 skeleton joints,
``pelvis`` first), markers (MarkerArray for RViz), and joint_states streamed at 30 Hz while the motion
plays (parameter ``stream_joint_states``).
"""
from __future__ import annotations

import time
from collections import OrderedDict

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

from dechoi_ros.body.urdf import body_urdf
from dechoi_ros.data.layout import FPS, WINDOW
from dechoi_ros.errors import DechoiError
from dechoi_ros.nodes.base import DechoiNode, node_main
from dechoi_ros.nodes.generator_inputs import GENERATOR_PARAMS, GeneratorInputs
from dechoi_ros.nodes.long_sequence import MotionChain
from dechoi_ros.nodes.models import text_features
from dechoi_ros.nodes.worker import NewestWinsWorker
from dechoi_ros.nodes.params import ParamSpec
from msg_adapters.interaction import body_trajectory_of, joint_trajectory_of
from msg_adapters.joints import axis_angles_to_joint_state
from msg_adapters.markers import interaction_markers, object_marker, skeleton_marker
from msg_adapters.path import path_positions, path_times
from msg_adapters.stamps import stamp_key
from msg_adapters.window_conditions import (WindowPairing, conditions_mismatch, request_from_conditions,
                                            string_to_conditions)

ACTION_PARAMS = GENERATOR_PARAMS + (
    ParamSpec("stream_joint_states", True, "stream joint_states at 30 Hz while a motion plays"),
    ParamSpec("publish_markers", True, "publish RViz markers of each motion"),
)


class ActionGeneratorNode(GeneratorInputs, DechoiNode):
    PARAMS = ACTION_PARAMS

    NAME, WORKER = "action_generator", True

    def setup(self) -> None:  # configure (base: DechoiNode)
        t0 = self.load_models()
        self.joint_trajectory_pub = self.advertise(JointTrajectory, "joint_trajectory")
        self.body_trajectory_pub = self.advertise(MultiDOFJointTrajectory, "body_trajectory")
        self.markers_pub = self.advertise(MarkerArray, "markers")
        self.joint_states_pub = self.advertise(JointState, "joint_states")
        self.advertise(String, "robot_description").publish(String(data=body_urdf()))  # latched: the body's URDF
        self.setup_inputs()
        self.pairing = WindowPairing()
        self.subscribe(PoseStamped, "object_goal", self._on_goal)
        self.subscribe(Path, "object_path", lambda m: self._on_path("object", m))
        self.subscribe(Path, "human_path", lambda m: self._on_path("human", m))
        self.subscribe(String, "window_conditions", lambda m: self._pair("conditions", string_to_conditions(m)))
        self._pairing_timer = self.create_timer(1.0, self._expire)
        self.chains: OrderedDict[tuple[int, int], MotionChain] = OrderedDict()
        self.long_worker = NewestWinsWorker("action_generator-long", self._job_failed)
        self._stream: tuple | None = None
        self._stream_timer = self.create_timer(1.0 / FPS, self._stream_step)
        self.health.set("load_s", f"{time.perf_counter() - t0:.2f}")
        self.get_logger().info(f"ready in {time.perf_counter() - t0:.1f} s")

    def _warm_up(self) -> None:
        from dechoi_ros.synthesis.request import SynthesisRequest
        from dechoi_ros.synthesis.staged import generate_actions, generate_paths

        req = SynthesisRequest("Lift the box.", "largebox", [1.5, 0.5])
        generate_actions(req, generate_paths(req, self.pipeline), self.pipeline)

    # ---------------------------------------------------------------- inputs
    def _on_goal(self, msg: PoseStamped) -> None:
        self.goal_request(msg)  # checked as in the trajectory generator; its arrival time gives the latency

    def _on_path(self, which: str, msg: Path) -> None:
        positions = path_positions(msg)
        times = path_times(msg)
        if len(positions) != WINDOW:
            raise DechoiError(f"{which}_path has {len(positions)} poses, the action generator takes {WINDOW}")
        if len(times) > 1 and not np.allclose(np.diff(times), 1.0 / FPS, atol=1e-3):
            raise DechoiError(f"{which}_path poses are not {FPS} Hz apart")
        self._pair(which, msg, (stamp_key(msg.header), int(round(times[0] * FPS))))

    def _pair(self, part: str, value, window=None) -> None:
        """A window's part arrived (module msg_adapters.window_conditions); work once all three are here."""
        parts = self.pairing.add(value.window_key if window is None else window, part, value, time.monotonic())
        self._expire()
        if parts is None:
            return
        cond, header = parts["conditions"], parts["object"].header
        obj, human = path_positions(parts["object"]), path_positions(parts["human"])
        self.health.set("last_window", f"{cond.describe()}: {cond.object}")
        if cond.sequence:
            self.long_worker.submit("window_conditions", lambda: self._fill_window(cond, obj, human, header))
            return
        from dechoi_ros.settings import cache_dir

        try:
            request = request_from_conditions(cond, self.params.as_dict(), cache_dir() / "meshes")
        except DechoiError as err:
            self.health.reject("window_conditions", f"{cond.describe()}: {err}")
            return
        goal = self.snapshots.get(cond.key)
        received = self.get_clock().now().nanoseconds * 1e-9 if goal is None else goal.received_s
        self.health.count("requests")
        self.submit("paths", lambda: self._fill(request, header, received, obj, human))

    def _expire(self) -> None:
        for reason in self.pairing.expired(time.monotonic()):
            self.health.reject("window_conditions", reason)

    # ------------------------------------------------------------------ work
    def _fill(self, request, header, received_s: float, object_path: np.ndarray, root_path: np.ndarray) -> None:
        from dechoi_ros.synthesis.staged import PathPlan, generate_actions

        feats = text_features(self.pipeline, request.instruction)
        plan = PathPlan(object_path, root_path, object_path[-1], {})
        item = generate_actions(request, plan, self.pipeline, text_features=feats)
        self.publish_motion(item, header)
        self.health.served(self.get_clock().now().nanoseconds * 1e-9 - received_s)

    def _fill_window(self, cond, object_path, root_path, header) -> None:
        """A long sequence's window: the first one under the TG's conditions, the next ones from this node's
        motion so far, refused when that is not where the TG planned them from."""
        from dechoi_ros.settings import cache_dir
        from dechoi_ros.synthesis.staged import PathPlan, generate_actions

        chain, start = self.chains.get(cond.key), cond.start_frame
        if chain is None and start != 0:
            raise DechoiError(f"{cond.describe()}: no first window of this sequence reached this node: refused")
        if chain is None:
            first = request_from_conditions(cond, self.params.as_dict(), cache_dir() / "meshes")
            chain = self.chains[cond.key] = MotionChain(cond.key, first)
            while len(self.chains) > 4:
                self.chains.popitem(last=False)
        request = chain.window_request(start, object_path[-1])
        mismatch = conditions_mismatch(cond, request)
        if mismatch:
            raise DechoiError(mismatch)
        item = generate_actions(request, PathPlan(object_path, root_path, object_path[-1], {}), self.pipeline,
                                text_features=text_features(self.pipeline, request.instruction))
        sequence = chain.add(item, start)
        self.publish_motion(sequence, header, stream_from=start)
        self.health.count("windows")

    def close(self) -> None:
        self.long_worker.shutdown()
        super().close()

    def publish_motion(self, item, header, stream_from: int = 0) -> None:
        # joint_trajectory first, what a consumer waits for: the body trajectory takes ten times as long to build
        self.joint_trajectory_pub.publish(joint_trajectory_of(item, header.frame_id, header.stamp))
        self.body_trajectory_pub.publish(body_trajectory_of(item, header.frame_id, header.stamp))
        if self.params.publish_markers:
            self.markers_pub.publish(interaction_markers(item, header.frame_id, header.stamp))
        if self.params.stream_joint_states:
            aa = np.concatenate([item.root_orient[:, None], item.pose_body.reshape(-1, 21, 3)], axis=1)
            self._stream = (time.monotonic() - stream_from / FPS, item, aa, header.frame_id)

    def _stream_step(self) -> None:
        """Publish the frame of the playing motion that is due now (30 Hz timer)."""
        if self._stream is None:
            return
        t0, item, aa, frame_id = self._stream
        f = int((time.monotonic() - t0) * FPS)
        if f >= len(aa):
            self._stream = None
            return
        stamp = self.get_clock().now().to_msg()
        self.joint_states_pub.publish(axis_angles_to_joint_state(aa[f], stamp))
        if self.params.publish_markers and f % 3 == 0:
            header = self.get_clock().now().to_msg()
            from msg_adapters.stamps import make_header

            h = make_header(frame_id, header)
            arr = MarkerArray(markers=[skeleton_marker(item.joints[f], h),
                                       object_marker(item.obj_vertices, item.obj_faces, item.obj_rot[f],
                                                     item.obj_trans[f], h)])
            self.markers_pub.publish(arr)


def main(args=None) -> None:
    node_main(ActionGeneratorNode, args)


if __name__ == "__main__":
    main()
