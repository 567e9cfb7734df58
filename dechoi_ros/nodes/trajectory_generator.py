"""trajectory_generator: the TG as a node. A goal in, the object and pelvis paths out (nav_msgs/Path, 30 Hz).

In: instruction, object_name / object_mesh, object_pose, human_state + human_root, map (optional: goals
off the map or inside an obstacle are refused), object_goal (one request each), plan (a DynaPlan plan:
a long sequence, see :mod:`dechoi_ros.nodes.long_sequence`). Out: object_path and human_path, one pose a
frame, each pose stamped goal stamp + frame / 30 s, the header the goal's (stamp and frame), so the action
generator and any client match them to the request; before them, on window_conditions, the conditions the
window was planned with (object, instruction, start state, goal; :mod:`msg_adapters.window_conditions`),
which the action generator synthesizes under.
"""
from __future__ import annotations

import itertools
import time

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from std_msgs.msg import Header, String
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

from dechoi_ros.data.layout import FPS
from dechoi_ros.nodes.base import DechoiNode, node_main
from dechoi_ros.nodes.generator_inputs import GENERATOR_PARAMS, GeneratorInputs, GoalRequest
from dechoi_ros.nodes.long_sequence import PlanFollower, first_window_request, read_plan
from dechoi_ros.nodes.models import text_features
from dechoi_ros.nodes.worker import NewestWinsWorker
from msg_adapters.path import array_to_path
from msg_adapters.stamps import stamp_key
from msg_adapters.window_conditions import conditions_of, conditions_to_string


class TrajectoryGeneratorNode(GeneratorInputs, DechoiNode):
    PARAMS = GENERATOR_PARAMS

    NAME, WORKER = "trajectory_generator", True

    def setup(self) -> None:  # configure (base: DechoiNode)
        t0 = self.load_models()
        self.object_path_pub = self.advertise(Path, "object_path")
        self.human_path_pub = self.advertise(Path, "human_path")
        self.conditions_pub = self.advertise(String, "window_conditions")
        self.window_ids = itertools.count()
        self.setup_inputs()
        self.subscribe(PoseStamped, "object_goal", self._on_goal)
        # long sequences: dynaplan's plan in, the action generator's motion back (module long_sequence)
        self.follower: PlanFollower | None = None
        self.long_header: Header | None = None
        self.motion_msgs: dict = {}
        self.long_worker = NewestWinsWorker("trajectory_generator-long", self._job_failed)
        self.subscribe(Path, "plan", self._on_plan)
        wanted = self._awaiting_motion  # every motion of the graph comes here; decoded only while a window waits
        self.subscribe(JointTrajectory, "joint_trajectory", lambda m: self._on_motion("joint", m), wanted=wanted)
        self.subscribe(MultiDOFJointTrajectory, "body_trajectory", lambda m: self._on_motion("body", m), wanted=wanted)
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
        self.publish_paths(plan.object_path, plan.root_path, goal.header, goal.request)
        self.health.served(self.get_clock().now().nanoseconds * 1e-9 - goal.received_s)

    # ---------------------------------------------------------- long sequences
    def _on_plan(self, msg: Path) -> None:
        plan = read_plan(msg)
        if self.follower is None or self.follower.key != plan.key:
            request = first_window_request(plan.piece, self.cond.object, self.cond.instruction, self.grid,
                                           self.params.as_dict())
            self.follower = PlanFollower(plan, request)
            self.long_header = Header(stamp=msg.header.stamp, frame_id=msg.header.frame_id or self.params.frame_id)
            self.health.count("long_sequences")
        else:
            self.follower.replan(plan.piece)
            self.health.count("replans")
        self._next_window()

    def _next_window(self) -> None:
        follower = self.follower
        nxt = follower.next_window() if follower is not None else None
        if nxt is None:
            return
        request, info = nxt
        header = self.long_header

        def job() -> None:
            from dechoi_ros.synthesis.staged import generate_paths

            plan = generate_paths(request, self.pipeline, text_features=text_features(self.pipeline, request.instruction))
            self.publish_paths(plan.object_path, plan.root_path, header, request, start_frame=info["start_frame"],
                               sequence=True)
            self.health.count("windows")

        self.long_worker.submit("plan", job)

    def _awaiting_motion(self) -> bool:
        return self.follower is not None and self.follower.waiting is not None

    def _on_motion(self, kind: str, msg) -> None:
        follower = self.follower
        if not self._awaiting_motion() or stamp_key(msg.header) != follower.key:
            return
        self.motion_msgs[kind] = msg
        if len(self.motion_msgs) < 2 or len(self.motion_msgs["joint"].points) != len(self.motion_msgs["body"].points):
            return
        from dechoi_ros.objects.catalog import resolve_object
        from dechoi_ros.synthesis import body as body_ops
        from msg_adapters.interaction import messages_to_interaction

        req = follower.job.request
        rest_offsets, trans2joint = body_ops.skeleton(req.human.betas)
        mesh = resolve_object(req.object)
        seq = messages_to_interaction(self.motion_msgs["joint"], self.motion_msgs["body"], obj_name=req.object,
                                      obj_vertices=mesh.vertices, obj_faces=mesh.faces, betas=req.human.betas,
                                      rest_offsets=rest_offsets, trans2joint=trans2joint,
                                      instruction=req.instruction, fps=FPS)
        self.motion_msgs = {}
        follower.motion(seq)
        self._next_window()

    def close(self) -> None:
        self.long_worker.shutdown()
        super().close()

    def publish_paths(self, object_path, root_path, header, request, start_frame: int = 0,
                      sequence: bool = False) -> None:
        """The window's conditions (``request``'s), then both paths under ``header``; pose i is stamped
        header + (start_frame + i) / FPS."""
        from msg_adapters.stamps import time_to_seconds

        cond = conditions_of(request, stamp_key(header), start_frame, next(self.window_ids), sequence)
        self.conditions_pub.publish(conditions_to_string(cond))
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
