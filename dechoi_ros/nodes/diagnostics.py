"""Per-node health on /diagnostics (diagnostic_msgs/DiagnosticArray), and the one-line rejection log.

Every node owns a :class:`NodeHealth`: counters of requests received, served,
rejected (by reason class) and dropped (superseded under load), the last
latency, and a status level (OK; WARN after a recent rejection or failure;
ERROR while a model failed to load). It publishes once a second and after
every served request, so a supervisor sees a node stall or refuse input.
"""
from __future__ import annotations

import threading
import time
from collections import Counter

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR
#: A rejection or failure keeps the status at WARN this long.
WARN_HOLD_S = 5.0
MAX_LOG_CHARS = 240


class NodeHealth:
    """Counters and status of one node, published on /diagnostics."""

    def __init__(self, node, period_s: float = 1.0) -> None:
        self.node = node
        self.name = f"{node.get_namespace().rstrip('/')}/{node.get_name()}"
        self.counts: Counter[str] = Counter()
        self.rejected: Counter[str] = Counter()  # by input topic
        self.last_latency_s = float("nan")
        self.last_reason = ""
        self.fatal = ""
        self._last_problem = -1e9
        self._extra: dict[str, str] = {}
        self._lock = threading.Lock()
        self._pub = node.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._timer = node.create_timer(period_s, self.publish)

    def count(self, key: str, n: int = 1) -> None:
        with self._lock:
            self.counts[key] += n

    def served(self, latency_s: float) -> None:
        with self._lock:
            self.counts["served"] += 1
            self.last_latency_s = float(latency_s)
        self.publish()

    def reject(self, topic: str, reason: str) -> None:
        """Count a refused input and log one line naming the topic and the reason."""
        line = " ".join(str(reason).split())[:MAX_LOG_CHARS]
        with self._lock:
            self.counts["rejected"] += 1
            self.rejected[topic] += 1
            self.last_reason = f"{topic}: {line}"
            self._last_problem = time.monotonic()
        self.node.get_logger().warning(f"rejected {topic}: {line}")

    def failure(self, what: str, reason: str) -> None:
        line = " ".join(str(reason).split())[:MAX_LOG_CHARS]
        with self._lock:
            self.counts["failed"] += 1
            self.last_reason = f"{what}: {line}"
            self._last_problem = time.monotonic()
        self.node.get_logger().error(f"{what} failed: {line}")

    def set(self, key: str, value) -> None:
        with self._lock:
            self._extra[key] = str(value)

    def status(self) -> DiagnosticStatus:
        with self._lock:
            if self.fatal:
                level, message = ERROR, self.fatal
            elif time.monotonic() - self._last_problem < WARN_HOLD_S:
                level, message = WARN, self.last_reason
            else:
                level, message = OK, "ok"
            values = {k: str(v) for k, v in sorted(self.counts.items())}
            values.update({f"rejected/{k}": str(v) for k, v in sorted(self.rejected.items())})
            values["last_latency_s"] = f"{self.last_latency_s:.4f}"
            values["last_reason"] = self.last_reason
            values.update(self._extra)
        return DiagnosticStatus(level=level, name=self.name, message=message[:MAX_LOG_CHARS],
                                hardware_id=self.node.get_name(),
                                values=[KeyValue(key=k, value=v) for k, v in values.items()])

    def publish(self) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.status = [self.status()]
        try:
            self._pub.publish(msg)
        except Exception:  # the context is shutting down
            pass
