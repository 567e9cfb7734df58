"""Open, validate, read and write rosbag2 bags with the ``rosbags`` library (no ROS install, no rclpy).

A bag is a folder: ``metadata.yaml`` plus one or more storage files, ``mcap`` (the default, as in
Jazzy) or ``sqlite3`` (``.db3``). Messages stay serialized (CDR bytes) end to end: the writer stores
the bytes a subscription received and the reader yields the bytes a publisher sends.

What is written (checked against rosbag2's Jazzy sources, see docs/ARCHITECTURE.md "bags/"):

- ``metadata.yaml`` in the version-9 schema that Jazzy's ``ros2 bag`` writes and reads:
  ``rosbag2_bagfile_information`` with version, storage_identifier, duration, starting_time,
  message_count, topics_with_message_count (topic_metadata: name, type, serialization_format,
  offered_qos_profiles, type_description_hash; message_count), compression_format,
  compression_mode, relative_file_paths, files (path, starting_time, duration, message_count),
  custom_data and ros_distro, in that order. In version 9 ``offered_qos_profiles`` is a YAML
  *sequence* of QoS mappings with string enums (``reliable``, ``transient_local``, ...), not the
  quoted YAML string of version <= 8; inside the storage files (mcap channel metadata, the sqlite3
  ``topics`` table) it stays a string, as rosbag2 does.
- Storage files named ``<bag>_<i>.mcap`` / ``<bag>_<i>.db3`` (ros2 bag's names), one more each
  time ``max_bag_size`` would be exceeded. Each is a complete file of its own, written by rosbags'
  ``Writer`` (mcap with schemas, chunk indexes and summary; sqlite3 schema version 4 with message
  definitions), so rosbags' and rosbag2's readers read every piece and the split bag as a whole.
- Crash safety: a file being written lives in ``<bag>/.recording/`` until it is complete, and
  ``metadata.yaml`` is written last, atomically (a temporary file, then ``os.replace``). A recording
  that is killed leaves a folder without ``metadata.yaml``, which every reader here refuses
  ("not a finished bag") instead of reading a partial bag as if it were complete.

Every bad bag raises :class:`BagError`, one line naming the file and what is wrong: a missing folder,
a missing or garbled ``metadata.yaml``, a missing, empty, truncated or corrupt storage file, the wrong
storage (an sqlite3 database where metadata says mcap, a ``.mcap`` name on an sqlite3 file, a
``--storage`` that is not the bag's), an unknown message type, an empty bag, counts that do not
match the storage. Reading never writes into the bag folder (sqlite3 is opened read-only and
immutable, so not even a journal appears).
"""
from __future__ import annotations

import os
import shutil
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping, NamedTuple, Sequence

from dechoi_ros.errors import DechoiError

#: Storage plugins, default first.
STORAGES = ("mcap", "sqlite3")
DEFAULT_STORAGE = "mcap"
EXTENSIONS = {"mcap": ".mcap", "sqlite3": ".db3"}
#: rosbag2 metadata version written (Jazzy's) and the newest one read.
METADATA_VERSION = 9
ROS_DISTRO = "jazzy"
METADATA_FILE = "metadata.yaml"
#: Where storage files being written live until they are complete.
RECORDING_DIR = ".recording"
#: Bytes each storage adds per message beyond its payload (mcap: the message record's 31 header bytes
#: + a 16-byte chunk-index entry; sqlite3: about one row header and index entry). ``max_bag_size``
#: counts payload plus this; the fixed parts of a file (header, schemas, summary) are not counted.
PER_MESSAGE_OVERHEAD = {"mcap": 47, "sqlite3": 32}

_MAGIC = {"mcap": b"\x89MCAP0\r\n", "sqlite3": b"SQLite format 3\x00"}
_ZSTD_MAGIC = b"\x28\xb5\x2f\xfd"

#: Keys of one QoS profile in version-9 metadata, in rosbag2's order, with the defaults used for a
#: profile given only in part (durations {0, 0} are rmw's "unspecified").
QOS_DEFAULTS: dict[str, Any] = {
    "history": "keep_last", "depth": 10, "reliability": "reliable", "durability": "volatile",
    "deadline": {"sec": 0, "nsec": 0}, "lifespan": {"sec": 0, "nsec": 0}, "liveliness": "automatic",
    "liveliness_lease_duration": {"sec": 0, "nsec": 0}, "avoid_ros_namespace_conventions": False,
}


class BagError(DechoiError):
    """A bag that cannot be used, explained in one line (the CLI exits with code 2)."""


class BagMessage(NamedTuple):
    topic: str
    msgtype: str
    timestamp_ns: int
    data: bytes


@dataclass(frozen=True)
class TopicSpec:
    """A topic of a bag: name, type, the QoS profiles its publishers offered (v9 mappings) and its count."""

    name: str
    msgtype: str
    qos: tuple[dict, ...] = ()
    message_count: int = 0
    serialization_format: str = "cdr"
    type_hash: str = ""


@dataclass(frozen=True)
class FileSpec:
    path: str
    start_ns: int
    duration_ns: int
    message_count: int
    size_bytes: int = 0


@lru_cache(maxsize=1)
def typestore():
    """The message types of ROS 2 Jazzy (rosbags' built-in store)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def known_type(msgtype: str) -> bool:
    return msgtype in typestore().fielddefs


def type_hash(msgtype: str) -> str:
    """The RIHS01 type description hash of a Jazzy type (what ``type_description_hash`` holds)."""
    return typestore().hash_rihs01(msgtype)


def type_hash_of(msgtype: str) -> str:
    """:func:`type_hash` (an alias for code whose arguments shadow the name)."""
    return type_hash(msgtype)


def serialize(msg: object, msgtype: str) -> bytes:
    """CDR bytes of a rosbags message object (tests and tools without rclpy)."""
    return bytes(typestore().serialize_cdr(msg, msgtype))


def deserialize(data: bytes, msgtype: str) -> object:
    return typestore().deserialize_cdr(data, msgtype)


def topic_name(name: str) -> str:
    """A topic name with its leading slash (``chatter`` -> ``/chatter``)."""
    name = str(name).strip()
    if not name or name == "/":
        raise BagError("an empty topic name")
    return name if name.startswith("/") else "/" + name


def _one_line(err: BaseException | str) -> str:
    text = str(err) or type(err).__name__
    return " ".join(text.split()).rstrip(".")


# ------------------------------------------------------------------------------------------ QoS
def normalize_qos(profile: Mapping[str, Any]) -> dict:
    """A complete version-9 QoS mapping (missing keys filled with :data:`QOS_DEFAULTS`)."""
    out = {}
    for key, default in QOS_DEFAULTS.items():
        value = profile.get(key, default)
        if isinstance(default, dict):
            value = {"sec": int(value["sec"]), "nsec": int(value["nsec"])}
        elif isinstance(default, str):
            value = str(value).lower()
        elif isinstance(default, bool):
            value = bool(value)
        else:
            value = int(value)
        out[key] = value
    return out


def _qos_to_rosbags(profiles: Iterable[Mapping[str, Any]]):
    from rosbags.rosbag2.metadata import parse_qos

    return parse_qos([normalize_qos(p) for p in profiles])


def _qos_from_rosbags(profiles) -> tuple[dict, ...]:
    from rosbags.rosbag2.metadata import dump_qos_v9

    return tuple(dump_qos_v9(list(profiles)))


# ------------------------------------------------------------------------------------ metadata
def _check(cond: bool, where: Path, what: str) -> None:
    if not cond:
        raise BagError(f"{where}: garbled metadata ({what})")


def _get(m: Mapping, key: str, kind: type | tuple, where: Path, prefix: str = ""):
    name = f"{prefix}{key}"
    _check(key in m, where, f"field {name} is missing")
    value = m[key]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    ok = isinstance(value, kinds) and not (isinstance(value, bool) and bool not in kinds)
    _check(ok, where, f"field {name} must be {' or '.join(k.__name__ for k in kinds)}")
    return value


def _nanoseconds(m: Mapping, key: str, sub: str, where: Path, prefix: str = "") -> int:
    block = _get(m, key, dict, where, prefix)
    value = _get(block, sub, int, where, f"{prefix}{key}.")
    _check(value >= 0, where, f"field {prefix}{key}.{sub} is negative")
    return value


def load_metadata(bag: Path) -> dict:
    """Parse and check ``metadata.yaml`` of a bag folder; the ``rosbag2_bagfile_information`` mapping."""
    import yaml

    bag = Path(bag)
    if not bag.exists():
        raise BagError(f"bag folder {bag} does not exist")
    if not bag.is_dir():
        raise BagError(f"{bag} is a file; a rosbag2 bag is a folder holding {METADATA_FILE} and storage files")
    where = bag / METADATA_FILE
    if not where.is_file():
        hint = " (an interrupted recording leaves none)" if (bag / RECORDING_DIR).exists() or any(
            p.suffix in (".mcap", ".db3") for p in bag.iterdir()) else ""
        raise BagError(f"{bag}: no {METADATA_FILE}: not a finished rosbag2 bag{hint}")
    try:
        text = where.read_bytes().decode("utf-8")
    except UnicodeDecodeError:
        raise BagError(f"{where}: garbled metadata (not UTF-8 text)") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        raise BagError(f"{where}: garbled metadata (not valid YAML"
                       f"{f' at line {mark.line + 1}' if mark is not None else ''})") from None
    _check(isinstance(doc, dict) and isinstance(doc.get("rosbag2_bagfile_information"), dict), where,
           "no rosbag2_bagfile_information mapping")
    m = doc["rosbag2_bagfile_information"]
    version = _get(m, "version", int, where)
    _check(version >= 1, where, f"version {version}")
    if version > METADATA_VERSION:
        raise BagError(f"{where}: metadata version {version} is newer than this tool reads "
                       f"(up to {METADATA_VERSION}, ROS 2 Jazzy)")
    _get(m, "storage_identifier", str, where)
    paths = _get(m, "relative_file_paths", list, where)
    _check(all(isinstance(p, str) and p for p in paths), where, "relative_file_paths must be file names")
    count = _get(m, "message_count", int, where)
    _check(count >= 0, where, "message_count is negative")
    _nanoseconds(m, "duration", "nanoseconds", where)
    _nanoseconds(m, "starting_time", "nanoseconds_since_epoch", where)
    topics = _get(m, "topics_with_message_count", list, where)
    for i, entry in enumerate(topics):
        prefix = f"topics_with_message_count[{i}]."
        _check(isinstance(entry, dict), where, f"{prefix[:-1]} must be a mapping")
        meta = _get(entry, "topic_metadata", dict, where, prefix)
        for key in ("name", "type", "serialization_format"):
            _get(meta, key, str, where, prefix + "topic_metadata.")
        n = _get(entry, "message_count", int, where, prefix)
        _check(n >= 0, where, f"{prefix}message_count is negative")
        qos = meta.get("offered_qos_profiles", [])
        try:
            _qos_to_rosbags_raw(qos)
        except Exception as err:  # noqa: BLE001 - any shape rosbags cannot read is garbled
            raise BagError(f"{where}: garbled metadata (offered_qos_profiles of {meta['name']}: "
                           f"{_one_line(err)})") from None
    _check(sum(e["message_count"] for e in topics) == count, where,
           "message_count is not the sum of the topics' counts")
    for key in ("compression_format", "compression_mode", "ros_distro"):
        if key in m and m[key] is not None:
            _get(m, key, str, where)
    files = m.get("files") or []
    _check(isinstance(files, list) and all(isinstance(f, dict) for f in files), where, "files must be a list")
    for i, entry in enumerate(files):
        prefix = f"files[{i}]."
        _get(entry, "path", str, where, prefix)
        _get(entry, "message_count", int, where, prefix)
        _nanoseconds(entry, "starting_time", "nanoseconds_since_epoch", where, prefix)
        _nanoseconds(entry, "duration", "nanoseconds", where, prefix)
    custom = m.get("custom_data")
    _check(custom is None or isinstance(custom, dict), where, "custom_data must be a mapping")
    return m


def _qos_to_rosbags_raw(qos):
    """rosbags' own parse of a metadata ``offered_qos_profiles`` (a v9 list or a v<=8 YAML string)."""
    from rosbags.rosbag2.metadata import parse_qos

    if qos in (None, "", []):
        return []
    if not isinstance(qos, (list, str)):
        raise ValueError("must be a list or a YAML string")
    return parse_qos(qos)


def _storage_of(path: Path) -> str | None:
    """``mcap`` / ``sqlite3`` / ``zstd`` by the file's first bytes, None if neither."""
    with path.open("rb") as f:
        head = f.read(16)
    for name, magic in _MAGIC.items():
        if head.startswith(magic):
            return name
    if head.startswith(_ZSTD_MAGIC):
        return "zstd"
    return None


def check_storage(bag: Path, m: Mapping, requested: str | None = None) -> list[Path]:
    """The storage files of a bag, each present, non-empty and of the bag's storage plugin."""
    storage = m["storage_identifier"]
    if storage not in STORAGES:
        raise BagError(f"{bag}: storage '{storage}' is not supported (choose from {', '.join(STORAGES)})")
    if requested is not None and requested != storage:
        raise BagError(f"wrong storage: {bag} is an {storage} bag, not {requested} (as --storage asked)")
    compressed = (m.get("compression_mode") or "").lower() == "file"
    files = []
    for rel in m["relative_file_paths"]:
        path = bag / Path(rel).name
        if not path.is_file():
            raise BagError(f"{bag}: storage file {path.name} listed in {METADATA_FILE} is missing")
        if path.stat().st_size == 0:
            raise BagError(f"{path}: empty storage file (truncated bag)")
        found = _storage_of(path)
        expected = "zstd" if compressed else storage
        if found != expected:
            what = {"mcap": "an mcap file", "sqlite3": "an sqlite3 database", "zstd": "a zstd-compressed file",
                    None: "neither mcap nor sqlite3"}[found]
            raise BagError(f"wrong storage: {path} is {what}, but {METADATA_FILE} says "
                           f"{storage}{' (file-compressed)' if compressed else ''}")
        files.append(path)
    return files


# -------------------------------------------------------------------------------------- reading
def _read_error(path: Path, err: BaseException) -> BagError:
    return BagError(f"{path}: truncated or corrupt storage ({_one_line(err)})")


class BagReader:
    """A checked, open bag: its topics and messages as raw CDR bytes.

    Opening checks everything up to the storage's own structure; ``verify`` (the default) also reads
    every message once and compares the counts with ``metadata.yaml``, so a truncated or altered bag
    fails here, before a player has published anything.
    """

    def __init__(self, path: str | os.PathLike, storage: str | None = None, verify: bool = True) -> None:
        self.path = Path(path)
        self.metadata = load_metadata(self.path)
        self.files = check_storage(self.path, self.metadata, storage)
        self.storage: str = self.metadata["storage_identifier"]
        topics: dict[str, TopicSpec] = {}
        for entry in self.metadata["topics_with_message_count"]:
            meta = entry["topic_metadata"]
            name, msgtype = meta["name"], meta["type"]
            if meta["serialization_format"] != "cdr":
                raise BagError(f"{self.path}: topic {name} is serialized as '{meta['serialization_format']}'; "
                               "only cdr is supported")
            if not known_type(msgtype):
                raise BagError(f"{self.path}: unknown message type {msgtype} on topic {name} "
                               "(not a ROS 2 Jazzy type this install knows)")
            if name in topics:
                if topics[name].msgtype != msgtype:
                    raise BagError(f"{self.path}: topic {name} has two types ({topics[name].msgtype}, {msgtype})")
                topics[name] = TopicSpec(name, msgtype, topics[name].qos,
                                         topics[name].message_count + entry["message_count"],
                                         type_hash=topics[name].type_hash)
                continue
            qos = _qos_from_rosbags(_qos_to_rosbags_raw(meta.get("offered_qos_profiles")))
            topics[name] = TopicSpec(name, msgtype, qos, entry["message_count"],
                                     type_hash=str(meta.get("type_description_hash") or ""))
        self.topics = topics
        if self.metadata["message_count"] == 0:
            raise BagError(f"{self.path}: empty bag (no messages)")
        self._reader = self._open()
        try:
            if verify:
                self.verify()
        except BaseException:
            self.close()
            raise

    def _open(self):
        from rosbags.rosbag2 import Reader

        reader = Reader(self.path)
        try:
            reader.open()
        except Exception as err:  # noqa: BLE001 - rosbags / apsw / OS errors: the bag is unreadable
            raise _read_error(self._culprit(), err) from None
        return reader

    def _culprit(self) -> Path:
        """The first storage file that rosbags cannot open on its own (else the bag folder)."""
        from rosbags.rosbag2 import Reader

        for path in self.files:
            try:
                with Reader(path):
                    pass
            except Exception:  # noqa: BLE001
                return path
        return self.path

    # ------------------------------------------------------------------ facts
    @property
    def start_ns(self) -> int:
        return int(self.metadata["starting_time"]["nanoseconds_since_epoch"])

    @property
    def duration_ns(self) -> int:
        return int(self.metadata["duration"]["nanoseconds"])

    @property
    def end_ns(self) -> int:
        return self.start_ns + self.duration_ns

    @property
    def message_count(self) -> int:
        return int(self.metadata["message_count"])

    # --------------------------------------------------------------- messages
    def select(self, topics: Iterable[str] | None) -> list[str]:
        """Topic names of the bag matching ``topics`` (None: all); a name not in the bag is an error."""
        if topics is None:
            return list(self.topics)
        names = [topic_name(t) for t in topics]
        missing = [n for n in names if n not in self.topics]
        if missing:
            raise BagError(f"{self.path}: topic(s) {', '.join(missing)} not in the bag "
                           f"(it has {', '.join(self.topics)})")
        return list(dict.fromkeys(names))

    def messages(self, topics: Iterable[str] | None = None, start_offset_s: float = 0.0) -> Iterator[BagMessage]:
        """(topic, msgtype, timestamp_ns, CDR bytes) in time order, from ``start_offset_s`` after the start."""
        if not start_offset_s >= 0.0:
            raise BagError(f"start offset must be >= 0 s, got {start_offset_s}")
        offset_ns = int(round(start_offset_s * 1e9))
        if offset_ns > self.duration_ns:
            raise BagError(f"start offset {start_offset_s:g} s is past the end of {self.path} "
                           f"(duration {self.duration_ns * 1e-9:.3f} s)")
        wanted = set(self.select(topics))
        conns = [c for c in self._connections() if c.topic in wanted]
        return self._iterate(conns, self.start_ns + offset_ns if offset_ns else None)

    def _connections(self) -> list:
        """The storage files' own connections.

        rosbags' directory reader yields only the storage connections that equal a requested one,
        QoS included; asking with the metadata's connections would silently skip a file whose
        recorded QoS differs from metadata.yaml's (legal, e.g. after an edit or a conversion), so
        the files' own connections are asked for, and topics are matched by name.
        """
        storages = getattr(self._reader.storage, "storages", None)
        if not storages:
            return list(self._reader.connections)
        return [c for storage in storages for c in storage.connections]

    def _iterate(self, conns, start: int | None) -> Iterator[BagMessage]:
        if not conns:
            return
        try:
            for conn, timestamp, data in self._reader.messages(conns, start=start):
                yield BagMessage(conn.topic, conn.msgtype, int(timestamp), bytes(data))
        except Exception as err:  # noqa: BLE001 - anything rosbags / apsw raise mid-file: a damaged storage
            raise _read_error(self.path, err) from None

    def verify(self) -> None:
        """Read every message once; the counts per topic must be those of ``metadata.yaml``."""
        counts = dict.fromkeys(self.topics, 0)
        for msg in self._iterate(self._connections(), None):
            if msg.topic not in counts:
                raise BagError(f"{self.path}: the storage holds topic {msg.topic}, which {METADATA_FILE} does not "
                               "list (altered bag)")
            counts[msg.topic] += 1
        for name, spec in self.topics.items():
            if counts[name] != spec.message_count:
                raise BagError(f"{self.path}: {METADATA_FILE} lists {spec.message_count} messages on {name} but the "
                               f"storage holds {counts[name]} (truncated or altered bag)")

    def file_specs(self) -> list[FileSpec]:
        out = []
        entries = {Path(f["path"]).name: f for f in self.metadata.get("files") or []}
        for path in self.files:
            f = entries.get(path.name)
            if f is None:
                out.append(FileSpec(path.name, 0, 0, -1, path.stat().st_size))
            else:
                out.append(FileSpec(path.name, f["starting_time"]["nanoseconds_since_epoch"],
                                    f["duration"]["nanoseconds"], f["message_count"], path.stat().st_size))
        return out

    def close(self) -> None:
        reader, self._reader = getattr(self, "_reader", None), None
        if reader is not None and reader.is_open:
            reader.close()

    def __enter__(self) -> "BagReader":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def open_bag(path: str | os.PathLike, storage: str | None = None, verify: bool = True) -> BagReader:
    return BagReader(path, storage, verify)


# -------------------------------------------------------------------------------------- writing
@dataclass
class _Piece:
    stem: str
    writer: Any
    conns: dict = field(default_factory=dict)
    start_ns: int = 2**63 - 1
    end_ns: int = 0
    count: int = 0
    size: int = 0


class BagWriter:
    """Write a bag of raw CDR messages, split into files of at most ``max_bag_size`` bytes (0: one file).

    Use as a context manager, or call :meth:`close` (finish: move the last file in place, write
    ``metadata.yaml``) or :meth:`abort` (stop; no metadata, so the folder never reads as a bag).
    The folder must not exist: a bag is never overwritten.
    """

    def __init__(self, path: str | os.PathLike, storage: str = DEFAULT_STORAGE, max_bag_size: int = 0,
                 custom_data: Mapping[str, str] | None = None) -> None:
        if storage not in STORAGES:
            raise BagError(f"storage must be one of {', '.join(STORAGES)}, got {storage!r}")
        if int(max_bag_size) < 0:
            raise BagError(f"max bag size must be >= 0 bytes, got {max_bag_size}")
        self.path = Path(path)
        if self.path.exists() or self.path.is_symlink():
            raise BagError(f"{self.path} exists already; a bag is never overwritten (choose a new output folder)")
        self.storage = storage
        self.max_bag_size = int(max_bag_size)
        self.custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self.topics: dict[str, TopicSpec] = {}
        self.counts: dict[str, int] = {}
        self.files: list[FileSpec] = []
        self._piece: _Piece | None = None
        self._done = False
        self.path.mkdir(parents=True)
        (self.path / RECORDING_DIR).mkdir()

    # ---------------------------------------------------------------- topics
    def add_topic(self, name: str, msgtype: str, qos: Sequence[Mapping[str, Any]] = (),
                  type_hash: str | None = None) -> TopicSpec:
        """Register a topic (before its first message); adding it again with the same type is a no-op."""
        name = topic_name(name)
        if not known_type(msgtype):
            raise BagError(f"unknown message type {msgtype} on topic {name} "
                           "(not a ROS 2 Jazzy type this install knows)")
        if name in self.topics:
            if self.topics[name].msgtype != msgtype:
                raise BagError(f"topic {name} is {self.topics[name].msgtype} in this bag, not {msgtype}")
            return self.topics[name]
        spec = TopicSpec(name, msgtype, tuple(normalize_qos(p) for p in qos),
                         type_hash=type_hash or type_hash_of(msgtype))
        self.topics[name] = spec
        self.counts[name] = 0
        if self._piece is not None:
            self._connect(self._piece, spec)
        return spec

    # --------------------------------------------------------------- writing
    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        if self._done:
            raise BagError(f"{self.path}: the bag is closed")
        name = topic if topic in self.topics else topic_name(topic)
        if name not in self.topics:
            raise BagError(f"{self.path}: topic {name} was not added before its first message")
        timestamp_ns = int(timestamp_ns)
        if timestamp_ns < 0:
            raise BagError(f"{self.path}: negative timestamp {timestamp_ns} on {name}")
        size = len(data) + PER_MESSAGE_OVERHEAD[self.storage]
        piece = self._piece
        if piece is None:
            piece = self._open_piece()
        elif self.max_bag_size and piece.count and piece.size + size > self.max_bag_size:
            self._close_piece()
            piece = self._open_piece()
        piece.writer.write(piece.conns[name], timestamp_ns, data)
        piece.count += 1
        piece.size += size
        piece.start_ns = min(piece.start_ns, timestamp_ns)
        piece.end_ns = max(piece.end_ns, timestamp_ns)
        self.counts[name] += 1

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    def _open_piece(self) -> _Piece:
        from rosbags.rosbag2 import StoragePlugin

        stem = f"{self.path.name}_{len(self.files)}"
        plugin = StoragePlugin.MCAP if self.storage == "mcap" else StoragePlugin.SQLITE3
        writer = _writer_class()(self.path / RECORDING_DIR / stem, version=METADATA_VERSION, storage_plugin=plugin)
        writer.open()
        piece = _Piece(stem, writer)
        for spec in self.topics.values():
            self._connect(piece, spec)
        self._piece = piece
        return piece

    def _connect(self, piece: _Piece, spec: TopicSpec) -> None:
        piece.conns[spec.name] = piece.writer.add_connection(
            spec.name, spec.msgtype, typestore=typestore(), offered_qos_profiles=_qos_to_rosbags(spec.qos))

    def _close_piece(self) -> None:
        piece, self._piece = self._piece, None
        piece.writer.close()
        name = piece.stem + EXTENSIONS[self.storage]
        folder = self.path / RECORDING_DIR / piece.stem
        target = self.path / name
        os.replace(folder / name, target)
        _fsync(target)  # on disk before metadata.yaml can name it
        shutil.rmtree(folder)
        self.files.append(FileSpec(name, piece.start_ns, piece.end_ns - piece.start_ns, piece.count,
                                   target.stat().st_size))

    # ---------------------------------------------------------------- finish
    def metadata(self) -> dict:
        """The ``metadata.yaml`` document of what was written (Jazzy's version-9 schema, its key order)."""
        start = min(f.start_ns for f in self.files)
        end = max(f.start_ns + f.duration_ns for f in self.files)
        info = {
            "version": METADATA_VERSION,
            "storage_identifier": self.storage,
            "duration": {"nanoseconds": end - start},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": self.message_count,
            "topics_with_message_count": [
                {"topic_metadata": {"name": s.name, "type": s.msgtype, "serialization_format": s.serialization_format,
                                    "offered_qos_profiles": [dict(p) for p in s.qos],
                                    "type_description_hash": s.type_hash},
                 "message_count": self.counts[s.name]}
                for s in self.topics.values()],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [f.path for f in self.files],
            "files": [{"path": f.path, "starting_time": {"nanoseconds_since_epoch": f.start_ns},
                       "duration": {"nanoseconds": f.duration_ns}, "message_count": f.message_count}
                      for f in self.files],
            "custom_data": dict(self.custom_data) or None,
            "ros_distro": ROS_DISTRO,
        }
        return {"rosbag2_bagfile_information": info}

    def close(self) -> Path:
        """Finish the bag; its folder. A bag without messages is not made (the folder is removed)."""
        if self._done:
            return self.path
        if self.message_count == 0:
            self.discard()
            raise BagError(f"no messages were recorded, so no bag was written ({self.path} removed)")
        try:
            if self._piece is not None:
                self._close_piece()
            write_metadata(self.path, self.metadata())
            shutil.rmtree(self.path / RECORDING_DIR, ignore_errors=True)
        except BaseException:
            self.abort()
            raise
        self._done = True
        return self.path

    def abort(self) -> None:
        """Stop without finishing: the open file is dropped, no ``metadata.yaml`` is written."""
        self._done = True
        piece, self._piece = self._piece, None
        if piece is not None:
            try:
                piece.writer.abort()
            except Exception:  # noqa: BLE001 - best effort on the way out
                pass
        shutil.rmtree(self.path / RECORDING_DIR, ignore_errors=True)

    def discard(self) -> None:
        """Abort and remove the whole folder (this writer created it)."""
        self.abort()
        shutil.rmtree(self.path, ignore_errors=True)

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


@lru_cache(maxsize=1)
def _writer_class():
    """rosbags' Writer, with its sqlite3 storage on rosbag2's default write pragmas.

    rosbag2's sqlite3 plugin writes with ``journal_mode=MEMORY`` and ``synchronous=OFF`` unless the
    "resilient" preset is asked for; rosbags' writer creates its tables in autocommit mode, one disk
    sync per statement (about 0.3 s a file here). Durability comes from one ``fsync`` of each finished
    file before ``metadata.yaml`` names it, and a killed recording never has a ``metadata.yaml``.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer

    class FastSqlite3Writer(Sqlite3Writer):
        SQLITE_SCHEMA = "PRAGMA journal_mode=MEMORY;\nPRAGMA synchronous=OFF;\n" + Sqlite3Writer.SQLITE_SCHEMA

    class DechoiWriter(Writer):
        STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.SQLITE3: FastSqlite3Writer}

    return DechoiWriter


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_metadata(bag: Path, doc: Mapping) -> Path:
    """Write ``metadata.yaml`` atomically (a temporary file in the folder, flushed, then renamed)."""
    import yaml

    target = Path(bag) / METADATA_FILE
    tmp = target.with_name(METADATA_FILE + ".tmp")
    text = yaml.safe_dump(dict(doc), sort_keys=False, default_flow_style=False, allow_unicode=True)
    with tmp.open("w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, target)
    return target
