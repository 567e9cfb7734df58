"""What every dechoi node shares: guarded subscriptions, health, the worker, and ``main``.

A subscription callback never lets an exception out: input arrives as raw bytes and is deserialized inside the
guard (even a string that is not UTF-8, which rclpy cannot convert, is refused with one line instead of killing
the executor), then validated and converted by ``msg_adapters``; a refusal is counted in diagnostics and logged.
"""
from __future__ import annotations

import contextlib
import os
import sys
from typing import Any, Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn as Result
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from std_msgs.msg import String

from dechoi_ros.errors import DechoiError
from dechoi_ros.nodes import qos
from dechoi_ros.nodes.diagnostics import NodeHealth
from dechoi_ros.nodes.params import ParamSpec, Params, declare
from dechoi_ros.nodes.worker import NewestWinsWorker
from msg_adapters.stamps import MAX_FUTURE_S, check_future_stamp  # noqa: F401  (MAX_FUTURE_S: for the callers)
from msg_adapters.stamps import check_utf8

DEFAULT_NAMESPACE = "dechoi"


AUTOSTART = ParamSpec("autostart", True, "configure and activate at start; false: wait for a lifecycle manager "
                      "(dechoi launch drives its children so)", read_only=True)


class DechoiNode(LifecycleNode):
    """A managed (lifecycle) node with declared parameters, a :class:`NodeHealth` and an optional worker.

    configure runs :meth:`setup` (models, publishers, timers; the worker starts; subscriptions are named),
    activate creates the subscriptions, deactivate destroys them, cleanup and shutdown also stop the workers
    (:meth:`close`) and destroy what setup made. With ``autostart`` (the default) the constructor goes to active
    and raises what made configure fail, as a plain node's constructor would."""

    #: Parameters of the node (subclasses extend), its name and whether it has a worker.
    PARAMS: Sequence[ParamSpec] = ()
    NAME, WORKER = "", False

    def __init__(self, name: str = "", namespace: str = DEFAULT_NAMESPACE, worker: bool | None = None,
                 **kwargs: Any) -> None:
        name, worker = name or self.NAME, self.WORKER if worker is None else worker
        super().__init__(name, namespace=namespace, **kwargs)
        self.params: Params = declare(self, (AUTOSTART, *self.PARAMS), self.on_parameter)
        self.health = NodeHealth(self)
        self._use_worker, self.worker, self._wanted, self._subs, self._made, self.error = worker, None, [], [], (), None
        if self.params.autostart and (self.trigger_configure() != Result.SUCCESS
                                      or self.trigger_activate() != Result.SUCCESS):
            raise self.error or DechoiError(f"{name}: could not be activated")

    def setup(self) -> None:
        """configure: load models, create publishers and timers, :meth:`subscribe` (subclasses)."""

    # ------------------------------------------------------------- lifecycle
    def on_configure(self, state) -> Result:
        before = (set(self.publishers), set(self.timers))
        try:
            self.worker = NewestWinsWorker(self.get_name(), self._job_failed) if self._use_worker else None
            self.setup()
        except Exception as err:  # reported by name (dechoi launch), raised by an autostarting constructor
            self.error = err
            self.get_logger().error(f"configure failed: {' '.join(str(err).split())}")
            with contextlib.suppress(Exception):  # release what a half-made setup made
                self.on_cleanup(state)
            return Result.FAILURE
        self._made = (set(self.publishers) - before[0], set(self.timers) - before[1])
        return Result.SUCCESS

    def on_activate(self, state) -> Result:
        self._subs = [self.create_subscription(*spec, raw=True) for spec in self._wanted]
        return super().on_activate(state)

    def on_deactivate(self, state) -> Result:
        for sub in self._subs:
            self.destroy_subscription(sub)
        self._subs = []
        return super().on_deactivate(state)

    def on_cleanup(self, state) -> Result:
        self.on_deactivate(state)
        self.close()
        for pub in self._made[0] if self._made else ():
            self.destroy_publisher(pub)
        for timer in self._made[1] if self._made else ():
            self.destroy_timer(timer)
        self._made, self._wanted = (), []
        return Result.SUCCESS

    on_shutdown = on_cleanup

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
    def subscribe(self, msg_type, topic: str, handler: Callable[[Any], None], profile=None,
                  wanted: Callable[[], bool] | None = None) -> None:
        """A subscription (made on activate) whose handler gets a deserialized message; a failure is refused.
        ``wanted``: while it returns False a message is counted, not decoded (decoding a large one holds the GIL)."""
        profile = qos.profile(topic) if profile is None else profile

        def callback(raw: bytes) -> None:
            self.health.count(f"received/{topic}")
            if wanted is not None and not wanted():
                return
            try:
                msg = deserialize_message(raw, msg_type)
                if msg_type is String:
                    check_utf8(raw, msg)
            except Exception as err:  # e.g. a string that is not UTF-8
                self.health.reject(topic, f"cannot decode {msg_type.__name__}: {type(err).__name__}: {err}")
                return
            try:
                handler(msg)
            except DechoiError as err:
                self.health.reject(topic, str(err))
            except Exception as err:  # a bad message never kills a node
                self.health.reject(topic, f"{type(err).__name__}: {err}")

        self._wanted.append((msg_type, topic, callback, profile))
        if self._state_machine.current_state[1] == "active":  # named after activate: made at once
            self._subs.append(self.create_subscription(msg_type, topic, callback, profile, raw=True))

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


def now_seconds(node: Node) -> float:
    return node.get_clock().now().nanoseconds * 1e-9


def check_not_future(node: Node, stamp_s: float, what: str) -> None:
    """DechoiError when ``stamp_s`` is more than MAX_FUTURE_S ahead of the node's clock (skipped while it reads 0)."""
    check_future_stamp(stamp_s, now_seconds(node), what)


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
                with contextlib.suppress(AttributeError):  # a node never configured has no workers to stop
                    node.close()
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
