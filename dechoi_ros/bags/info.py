"""What ``dechoi bag info`` prints: a checked bag's files, times, storage and topics (like ``ros2 bag info``)."""
from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

from dechoi_ros.bags.storage import BagReader, FileSpec, TopicSpec


@dataclass(frozen=True)
class BagInfo:
    path: Path
    storage: str
    version: int
    ros_distro: str
    start_ns: int
    duration_ns: int
    message_count: int
    size_bytes: int
    compression_format: str
    compression_mode: str
    files: tuple[FileSpec, ...]
    topics: tuple[TopicSpec, ...]
    custom_data: dict

    @property
    def end_ns(self) -> int:
        return self.start_ns + self.duration_ns


def bag_info(path: str | os.PathLike, storage: str | None = None) -> BagInfo:
    """Open and verify a bag (every message is read once) and describe it."""
    with BagReader(path, storage=storage, verify=True) as reader:
        m = reader.metadata
        files = tuple(reader.file_specs())
        return BagInfo(
            path=reader.path, storage=reader.storage, version=int(m["version"]),
            ros_distro=str(m.get("ros_distro") or ""), start_ns=reader.start_ns, duration_ns=reader.duration_ns,
            message_count=reader.message_count, size_bytes=sum(f.size_bytes for f in files),
            compression_format=str(m.get("compression_format") or ""),
            compression_mode=str(m.get("compression_mode") or ""),
            files=files, topics=tuple(reader.topics.values()), custom_data=dict(m.get("custom_data") or {}))


def human_size(n: int) -> str:
    size = float(n)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if size < 1024 or unit == "GiB":
            return f"{size:.0f} {unit}" if unit == "B" else f"{size:.1f} {unit}"
        size /= 1024
    return f"{n} B"  # pragma: no cover


def stamp(ns: int) -> str:
    """Local time with nanoseconds, then seconds since the epoch (ros2 bag info's form)."""
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return f"{time.strftime('%b %d %Y %H:%M:%S', time.localtime(sec))}.{nsec:09d} ({sec}.{nsec:09d})"


def _qos_summary(topic: TopicSpec) -> str:
    if not topic.qos:
        return "-"
    kinds = sorted({f"{p['reliability']}/{p['durability']}" for p in topic.qos})
    return ", ".join(kinds)


def format_info(info: BagInfo) -> str:
    sec, nsec = divmod(info.duration_ns, 1_000_000_000)
    compression = (f"{info.compression_format} ({info.compression_mode})" if info.compression_mode else "none")
    lines = [
        f"Bag:               {info.path}",
        f"Files:             {info.files[0].path}" if info.files else "Files:",
        *(f"                   {f.path}" for f in info.files[1:]),
        f"Bag size:          {human_size(info.size_bytes)}",
        f"Storage id:        {info.storage} (metadata version {info.version})",
        f"ROS distro:        {info.ros_distro or '-'}",
        f"Duration:          {sec}.{nsec:09d}s",
        f"Start:             {stamp(info.start_ns)}",
        f"End:               {stamp(info.end_ns)}",
        f"Messages:          {info.message_count}",
        f"Compression:       {compression}",
    ]
    name_w = max((len(t.name) for t in info.topics), default=5)
    type_w = max((len(t.msgtype) for t in info.topics), default=4)
    lines.append(f"Topic information: {len(info.topics)} topic(s)")
    for t in info.topics:
        lines.append(f"  {t.name:<{name_w}}  {t.msgtype:<{type_w}}  {t.message_count:>8} msgs  "
                     f"{t.serialization_format}  qos {_qos_summary(t)}")
    if len(info.files) > 1:
        lines.append(f"Split files:       {len(info.files)}")
        for f in info.files:
            lines.append(f"  {f.path}  {f.message_count} msgs  {human_size(f.size_bytes)}  "
                         f"+{(f.start_ns - info.start_ns) * 1e-9:.3f} s for {f.duration_ns * 1e-9:.3f} s")
    if info.custom_data:
        lines.append("Custom data:       " + ", ".join(f"{k}={v}" for k, v in sorted(info.custom_data.items())))
    return "\n".join(lines)
