"""What every dechoi node shares: guarded subscriptions, health, the worker, and ``main``.

A subscription callback never lets an exception out: input arrives as raw
bytes and is deserialized inside the guard (so even a string that is not
valid UTF-8, which rclpy cannot convert, is refused with one line instead of
killing the executor), then validated and converted by ``msg_adapters``.
Any refusal is counted in diagnostics and logged once, and the node answers
the next good message.
"""
from __future__ import annotations

import os
import sys
import time
from typing import Any, Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from std_msgs.msg import String

from dechoi_ros.errors import DechoiError
from dechoi_ros.nodes import qos
from dechoi_ros.nodes.diagnostics import NodeHealth
from dechoi_ros.nodes.params import ParamSpec, Params, declare
from dechoi_ros.nodes.worker import NewestWinsWorker

DEFAULT_NAMESPACE = "dechoi"


class DechoiNode(Node):
    """A node with declared parameters, a :class:`NodeHealth` and an optional newest-wins worker."""

    #: Parameters of the node (subclasses extend).
    PARAMS: Sequence[ParamSpec] = ()

    def __init__(self, name: str, namespace: str = DEFAULT_NAMESPACE, worker: bool = False, **kwargs: Any) -> None:
        super().__init__(name, namespace=namespace, **kwargs)
        self.params: Params = declare(self, self.PARAMS, self.on_parameter)
        self.health = NodeHealth(self)
        self.worker = NewestWinsWorker(name, self._job_failed) if worker else None

    # ------------------------------------------------------------------ hooks
    def on_parameter(self, name: str, value: Any) -> None:
        """Called after an accepted parameter change (subclasses react)."""

    def _job_failed(self, job: str, exc: BaseException) -> None:
        reason = str(exc) if isinstance(exc, DechoiError) else f"{type(exc).__name__}: {exc}"
        if isinstance(exc, DechoiError):
            self.health.reject(job, reason)
        else:
            self.health.failure(job, reason)

    # ------------------------------------------------------------ interfaces
    def subscribe(self, msg_type, topic: str, handler: Callable[[Any], None], profile=None):
        """A subscription whose handler gets a deserialized message; any failure is refused, not raised."""
        profile = qos.profile(topic) if profile is None else profile

        def callback(raw: bytes) -> None:
            self.health.count(f"received/{topic}")
            try:
                msg = deserialize_message(raw, msg_type)
                if msg_type is String:
                    _check_utf8(raw, msg)
            except Exception as err:  # e.g. a string that is not UTF-8
                self.health.reject(topic, f"cannot decode {msg_type.__name__}: {type(err).__name__}: {err}")
                return
            try:
                handler(msg)
            except DechoiError as err:
                self.health.reject(topic, str(err))
            except Exception as err:  # a bad message never kills a node
                self.health.reject(topic, f"{type(err).__name__}: {err}")

        return self.create_subscription(msg_type, topic, callback, profile, raw=True)

    def advertise(self, msg_type, topic: str, profile=None):
        return self.create_publisher(msg_type, topic, qos.profile(topic) if profile is None else profile)

    def submit(self, job_name: str, job: Callable[[], None]) -> None:
        """Hand heavy work to the worker (newest wins); a superseded job is counted as dropped."""
        if self.worker is None:
            raise RuntimeError(f"{self.get_name()} has no worker")
        if self.worker.submit(job_name, job):
            self.health.count("dropped")
            self.get_logger().info(f"{job_name}: a newer request superseded a waiting one "
                                   f"({self.worker.stats.dropped} dropped so far)")

    def close(self) -> None:
        """Stop the worker (the running job finishes first when it can)."""
        if self.worker is not None:
            self.worker.shutdown()


def _check_utf8(raw: bytes, msg: String) -> None:
    """Raise UnicodeDecodeError when a serialized std_msgs/String is not UTF-8.

    rclpy decodes such a string with replacement characters instead of failing, so a
    corrupted instruction would pass as text; the CDR payload (4-byte encapsulation, uint32
    length with the NUL, bytes) is decoded strictly whenever the result has a U+FFFD.
    """
    if "\ufffd" not in msg.data:
        return
    order = "little" if raw[1] & 1 else "big"
    n = int.from_bytes(raw[4:8], order)
    bytes(raw[8:8 + n]).rstrip(b"\0").decode("utf-8")


def now_seconds(node: Node) -> float:
    return node.get_clock().now().nanoseconds * 1e-9


#: A stamp this far ahead of a node's clock is refused: accepted, it would make every later message look
#: out of order (a goal, a PoseArray) until the clock caught up.
MAX_FUTURE_S = 10.0


def check_not_future(node: Node, stamp_s: float, what: str) -> None:
    """DechoiError when ``stamp_s`` is more than MAX_FUTURE_S ahead of the node's clock (skipped while it reads 0)."""
    now = now_seconds(node)
    if now > 0 and stamp_s - now > MAX_FUTURE_S:
        raise DechoiError(f"{what} stamp is {stamp_s - now:.3g} s ahead of this node's clock (at most "
                          f"{MAX_FUTURE_S:g} s): a wrong clock would hold every later one as out of order")


def run_nodes(factories: Sequence[Callable[[], Node]], args: Sequence[str] | None = None,
              multi_threaded: bool | None = None) -> int:
    """Init rclpy, build the nodes, spin until SIGINT / SIGTERM; a clean exit (0) with no traceback.

    A node that cannot start (a bad parameter, a missing checkpoint) prints one line and returns 2.
    """
    multi_threaded = len(factories) > 1 if multi_threaded is None else multi_threaded
    nodes: list[Node] = []
    # The default context: rclpy's SIGINT / SIGTERM handlers shut it down and wake the executor.
    try:
        rclpy.init(args=list(args) if args is not None else None)
        try:
            for make in factories:
                nodes.append(make())
        except (DechoiError, ValueError) as err:
            print(f"error: {' '.join(str(err).split())}", file=sys.stderr)
            return 2
        executor = MultiThreadedExecutor(num_threads=max(2, len(nodes) + 1)) if multi_threaded \
            else SingleThreadedExecutor()
        for node in nodes:
            executor.add_node(node)
        try:
            executor.spin()
        finally:
            for node in nodes:
                close = getattr(node, "close", None)
                if close is not None:
                    close()
            executor.shutdown(timeout_sec=1.0)
            for node in nodes:
                node.destroy_node()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        rclpy.try_shutdown()
    return 0


def node_main(factory: Callable[[], Node], args: Sequence[str] | None = None) -> None:
    """The body of a node's console script."""
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    sys.exit(run_nodes([factory], sys.argv if args is None else args))


def wall_clock() -> float:
    return time.perf_counter()
