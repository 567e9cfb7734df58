"""trajectory_generator: the TG as a node. A goal in, the object and pelvis paths out (nav_msgs/Path, 30 Hz).

In: instruction, object_name / object_mesh, object_pose, human_state + human_root, map (optional: goals
off the map or inside an obstacle are refused), object_goal (one request each), plan (a DynaPlan plan:
a long sequence, see :mod:`dechoi_ros.nodes.long_sequence`). Out: object_path and human_path, one pose a
frame, each pose stamped goal stamp + frame / 30 s, the header the goal's (stamp and frame), so the action
generator and any client match them to the request.
"""
from __future__ import annotations

import time

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path

from dechoi_ros.data.layout import FPS
from dechoi_ros.nodes.base import DechoiNode, node_main
from dechoi_ros.nodes.generator_inputs import GENERATOR_PARAMS, GeneratorInputs, GoalRequest
from dechoi_ros.nodes.models import shared_pipeline, text_features
from msg_adapters.path import array_to_path


class TrajectoryGeneratorNode(GeneratorInputs, DechoiNode):
    PARAMS = GENERATOR_PARAMS

    def __init__(self, **kwargs) -> None:
        super().__init__("trajectory_generator", worker=True, **kwargs)
        t0 = time.perf_counter()
        self.pipeline = shared_pipeline(self.params.checkpoints, self.params.torch_threads)
        if self.params.warmup:  # before any topic exists: once discovered, the node is ready
            self._warm_up()
        self.object_path_pub = self.advertise(Path, "object_path")
        self.human_path_pub = self.advertise(Path, "human_path")
        self.setup_inputs()
        self.subscribe(PoseStamped, "object_goal", self._on_goal)
        self.health.set("load_s", f"{time.perf_counter() - t0:.2f}")
        self.get_logger().info(f"ready in {time.perf_counter() - t0:.1f} s (checkpoints: "
                               f"{self.params.checkpoints or 'shipped'})")

    def _warm_up(self) -> None:
        from dechoi_ros.synthesis.request import SynthesisRequest
        from dechoi_ros.synthesis.staged import generate_paths

        generate_paths(SynthesisRequest("Lift the box.", "largebox", [1.5, 0.5]), self.pipeline)

    def _on_goal(self, msg: PoseStamped) -> None:
        goal = self.goal_request(msg)
        self.health.count("requests")
        self.submit("object_goal", lambda: self._plan(goal))

    def _plan(self, goal: GoalRequest) -> None:
        from dechoi_ros.synthesis.staged import generate_paths

        feats = text_features(self.pipeline, goal.request.instruction)
        plan = generate_paths(goal.request, self.pipeline, text_features=feats)
        self.publish_paths(plan.object_path, plan.root_path, goal.header)
        self.health.served(self.get_clock().now().nanoseconds * 1e-9 - goal.received_s)

    def publish_paths(self, object_path, root_path, header, start_frame: int = 0) -> None:
        """Both paths under ``header``; pose i is stamped header + (start_frame + i) / FPS."""
        from msg_adapters.stamps import time_to_seconds

        t0 = time_to_seconds(header.stamp) + start_frame / FPS
        obj = array_to_path(object_path, header.frame_id, t0, dt=1.0 / FPS)
        root = array_to_path(root_path, header.frame_id, t0, dt=1.0 / FPS)
        obj.header.stamp = root.header.stamp = header.stamp
        self.object_path_pub.publish(obj)
        self.human_path_pub.publish(root)


def main(args=None) -> None:
    node_main(TrajectoryGeneratorNode, args)


if __name__ == "__main__":
    main()
