"""Bags without ROS: write / read round trips (mcap, sqlite3, split), Jazzy's metadata schema, info,
and every bad bag -> one line, exit code 2, the folder untouched."""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

from dechoi_ros.bags.info import bag_info, format_info
from dechoi_ros.bags.storage import (BagError, BagReader, BagWriter, QOS_DEFAULTS, RECORDING_DIR, deserialize,
                                     serialize, type_hash, typestore)
from dechoi_ros.cli import main

T0 = 1_700_000_000_000_000_000  # ns since the epoch
STRING, POSE, GRID = "std_msgs/msg/String", "geometry_msgs/msg/PoseStamped", "nav_msgs/msg/OccupancyGrid"
LATCHED_QOS = {"history": "keep_last", "depth": 1, "reliability": "reliable", "durability": "transient_local"}
JAZZY_KEYS = ["version", "storage_identifier", "duration", "starting_time", "message_count",
              "topics_with_message_count", "compression_format", "compression_mode", "relative_file_paths",
              "files", "custom_data", "ros_distro"]


# ------------------------------------------------------------------------------------------ messages
def _t():
    return typestore().types


def header(ns: int, frame: str = "map"):
    t = _t()
    return t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
                                    frame_id=frame)


def pose(x: float, y: float):
    t = _t()
    return t["geometry_msgs/msg/Pose"](position=t["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                                       orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))


def string_cdr(text: str) -> bytes:
    return serialize(_t()[STRING](data=text), STRING)


def pose_cdr(ns: int, x: float) -> bytes:
    return serialize(_t()[POSE](header=header(ns), pose=pose(x, -x)), POSE)


def grid_cdr(ns: int) -> bytes:
    t = _t()
    info = t["nav_msgs/msg/MapMetaData"](map_load_time=header(ns).stamp, resolution=0.1, width=4, height=3,
                                         origin=pose(-1.0, -2.0))
    data = np.array([0, 100, -1, 0, 0, 100, 0, 0, 0, 0, 100, -1], np.int8)
    return serialize(t[GRID](header=header(ns), info=info, data=data), GRID)


def schedule(n: int = 20):
    """(topic, ns, cdr): a latched map at t0, strings every 0.1 s, poses every 0.2 s."""
    out = [("/dechoi/map", T0, grid_cdr(T0))]
    for i in range(n):
        out.append(("/bagtest/chatter", T0 + i * 100_000_000, string_cdr(f"hello {i}")))
        if i % 2 == 0:
            out.append(("/dechoi/object_pose", T0 + i * 100_000_000 + 1, pose_cdr(T0 + i * 100_000_000, 0.1 * i)))
    return out


def write_bag(path: Path, storage: str = "mcap", max_bag_size: int = 0, messages=None) -> Path:
    messages = schedule() if messages is None else messages
    with BagWriter(path, storage=storage, max_bag_size=max_bag_size) as w:
        w.add_topic("/dechoi/map", GRID, [LATCHED_QOS])
        w.add_topic("/bagtest/chatter", STRING, [{"reliability": "reliable", "durability": "volatile"}])
        w.add_topic("/dechoi/object_pose", POSE)
        for topic, ns, data in messages:
            w.write(topic, ns, data)
    return path


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp("bags")
    return {storage: write_bag(root / f"good_{storage}", storage) for storage in ("mcap", "sqlite3")}


def snapshot(path: Path):
    """Names, sizes, mtimes and contents of everything at ``path`` and beside it."""
    def one(p: Path):
        st = p.lstat()
        digest = hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else None
        return (p.is_dir(), st.st_size, st.st_mtime_ns, digest)

    state = {"siblings": sorted(os.listdir(path.parent)) if path.parent.exists() else None}
    if path.exists():
        state[""] = one(path)
        if path.is_dir():
            state.update({str(p.relative_to(path)): one(p) for p in sorted(path.rglob("*"))})
    return state


# ------------------------------------------------------------------------------------------ round trips
@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_round_trip(bags, storage):
    expected = sorted(schedule(), key=lambda m: m[1])
    with BagReader(bags[storage]) as reader:
        assert reader.storage == storage
        assert reader.message_count == len(expected)
        assert reader.start_ns == T0 and reader.end_ns == expected[-1][1]
        got = list(reader.messages())
        assert [(m.topic, m.timestamp_ns, m.data) for m in got] == expected
        assert {t: s.msgtype for t, s in reader.topics.items()} == {
            "/dechoi/map": GRID, "/bagtest/chatter": STRING, "/dechoi/object_pose": POSE}
        grid = deserialize(got[0].data, GRID)
        assert (grid.info.width, grid.info.height) == (4, 3) and list(grid.data[:3]) == [0, 100, -1]
        assert deserialize(got[1].data, STRING).data == "hello 0"
        latched = reader.topics["/dechoi/map"].qos[0]
        assert latched["durability"] == "transient_local" and latched["depth"] == 1
        # start offset and topic filter
        late = list(reader.messages(["bagtest/chatter"], start_offset_s=1.45))
        assert [deserialize(m.data, STRING).data for m in late] == [f"hello {i}" for i in range(15, 20)]
    # a third-party reader (rosbags' own) reads it the same
    from rosbags.rosbag2 import Reader

    with Reader(bags[storage]) as other:
        assert [(c.topic, t, bytes(d)) for c, t, d in other.messages()] == expected


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_split_by_size(tmp_path, storage):
    messages = [("/bagtest/chatter", T0 + i * 10_000_000, string_cdr(f"{i:03d}" + "x" * 150)) for i in range(60)]
    limit = 2000
    path = write_bag(tmp_path / "split", storage, max_bag_size=limit, messages=messages)
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    ext = ".mcap" if storage == "mcap" else ".db3"
    names = meta["relative_file_paths"]
    assert len(names) > 3 and names == [f"split_{i}{ext}" for i in range(len(names))]
    assert sorted(p.name for p in path.iterdir()) == sorted(names + ["metadata.yaml"])  # no .recording left
    per_msg = len(messages[0][2]) + (47 if storage == "mcap" else 32)
    assert all(f["message_count"] * per_msg <= limit for f in meta["files"])
    assert sum(f["message_count"] for f in meta["files"]) == 60
    starts = [f["starting_time"]["nanoseconds_since_epoch"] for f in meta["files"]]
    assert starts == sorted(starts) and starts[0] == T0
    with BagReader(path) as reader:
        assert [(m.topic, m.timestamp_ns, m.data) for m in reader.messages()] == messages
    from rosbags.rosbag2 import Reader

    with Reader(path) as other:
        assert other.message_count == 60 and len(list(other.messages())) == 60


def test_metadata_is_jazzy_schema(bags):
    for storage, path in bags.items():
        doc = yaml.safe_load((path / "metadata.yaml").read_text())
        assert list(doc) == ["rosbag2_bagfile_information"]
        m = doc["rosbag2_bagfile_information"]
        assert list(m) == JAZZY_KEYS  # the order of rosbag2's YAML encoder
        assert m["version"] == 9 and m["storage_identifier"] == storage and m["ros_distro"] == "jazzy"
        assert m["compression_format"] == "" and m["compression_mode"] == "" and m["custom_data"] is None
        assert m["message_count"] == sum(t["message_count"] for t in m["topics_with_message_count"])
        assert m["relative_file_paths"] == [f["path"] for f in m["files"]]
        assert list(m["files"][0]) == ["path", "starting_time", "duration", "message_count"]
        for entry in m["topics_with_message_count"]:
            meta = entry["topic_metadata"]
            assert list(meta) == ["name", "type", "serialization_format", "offered_qos_profiles",
                                  "type_description_hash"]
            assert meta["serialization_format"] == "cdr"
            assert meta["type_description_hash"] == type_hash(meta["type"])
            assert meta["type_description_hash"].startswith("RIHS01_")
            # version 9: a YAML sequence of QoS mappings with string enums, not a quoted string
            assert isinstance(meta["offered_qos_profiles"], list)
            for qos in meta["offered_qos_profiles"]:
                assert list(qos) == list(QOS_DEFAULTS)
                assert qos["reliability"] in ("reliable", "best_effort") and isinstance(qos["depth"], int)
    assert "std_msgs/msg/String" in typestore().fielddefs
    # the well-known Jazzy hash of std_msgs/msg/String (rclpy reports the same; test_bag_ros checks live)
    assert type_hash(STRING) == "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"


JAZZY_WRITTEN = """\
rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: {duration}
  starting_time:
    nanoseconds_since_epoch: {start}
  message_count: {count}
  topics_with_message_count:
    - topic_metadata:
        name: /bagtest/chatter
        type: std_msgs/msg/String
        serialization_format: cdr
        offered_qos_profiles:
          - history: unknown
            depth: 0
            reliability: reliable
            durability: volatile
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18
      message_count: {count}
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - {file}
  files:
    - path: {file}
      starting_time:
        nanoseconds_since_epoch: {start}
      duration:
        nanoseconds: {duration}
      message_count: {count}
  custom_data: ~
  ros_distro: jazzy
"""

IRON_WRITTEN_QOS = ('"- history: 3\\n  depth: 0\\n  reliability: 1\\n  durability: 2\\n  deadline:\\n    sec: 0\\n'
                    '    nsec: 0\\n  lifespan:\\n    sec: 0\\n    nsec: 0\\n  liveliness: 1\\n'
                    '  liveliness_lease_duration:\\n    sec: 0\\n    nsec: 0\\n'
                    '  avoid_ros_namespace_conventions: false"')


def test_reads_metadata_as_rosbag2_writes_it(tmp_path):
    """A metadata.yaml in yaml-cpp's form (Jazzy, v9) and in Iron's (v8: QoS as a string) both read."""
    messages = [("/bagtest/chatter", T0 + i * 50_000_000, string_cdr(f"m{i}")) for i in range(5)]
    src = tmp_path / "src"
    with BagWriter(src) as w:
        w.add_topic("/bagtest/chatter", STRING)
        for m in messages:
            w.write(*m)
    text = JAZZY_WRITTEN.format(duration=200_000_000, start=T0, count=5, file="src_0.mcap")
    for name, body in (("jazzy", text),
                       ("iron", text.replace("version: 9", "version: 8").replace(
                           text[text.index("        offered_qos_profiles:"):text.index("        type_description")],
                           f"        offered_qos_profiles: {IRON_WRITTEN_QOS}\n"))):
        bag = tmp_path / name
        shutil.copytree(src, bag)
        (bag / "metadata.yaml").write_text(body)
        with BagReader(bag) as reader:
            assert [m.data for m in reader.messages()] == [m[2] for m in messages]
            qos = reader.topics["/bagtest/chatter"].qos[0]
            assert qos["reliability"] == "reliable" and qos["durability"] == "volatile"


def test_info(bags, capsys):
    info = bag_info(bags["mcap"])
    assert info.message_count == 31 and info.storage == "mcap" and len(info.files) == 1
    assert {t.name: t.message_count for t in info.topics} == {"/dechoi/map": 1, "/bagtest/chatter": 20,
                                                              "/dechoi/object_pose": 10}
    assert abs(info.duration_ns - 1_900_000_000) <= 1
    text = format_info(info)
    for part in ("mcap", "jazzy", "Messages:          31", "/bagtest/chatter", "std_msgs/msg/String",
                 "reliable/transient_local", "1.900000000s"):
        assert part in text
    assert main(["bag", "info", str(bags["sqlite3"])]) == 0
    out = capsys.readouterr().out
    assert "sqlite3" in out and "good_sqlite3_0.db3" in out and "nav_msgs/msg/OccupancyGrid" in out


def test_writer_refusals(tmp_path, capsys):
    with pytest.raises(BagError, match="exists already"):
        BagWriter(tmp_path)
    w = BagWriter(tmp_path / "w")
    with pytest.raises(BagError, match="unknown message type"):
        w.add_topic("/x", "dechoi_test_msgs/msg/Nope")
    with pytest.raises(BagError, match="not added"):
        w.write("/y", 0, b"")
    with pytest.raises(BagError, match="no messages"):
        w.close()
    assert not (tmp_path / "w").exists()  # an empty bag is never made
    # the CLI refuses an existing --out folder before anything starts
    keep = tmp_path / "keep"
    keep.mkdir()
    (keep / "precious.txt").write_text("x")
    before = snapshot(keep)
    assert main(["bag", "record", "--topics", "/x", "--out", str(keep)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "exists already" in err
    assert snapshot(keep) == before


def test_killed_recording_never_reads_as_a_bag(tmp_path, capsys):
    path = tmp_path / "killed"
    code = textwrap.dedent(f"""
        import os, sys
        from dechoi_ros.bags.storage import BagWriter, serialize, typestore
        w = BagWriter({str(path)!r}, max_bag_size=600)
        w.add_topic('/x', 'std_msgs/msg/String')
        msg = serialize(typestore().types['std_msgs/msg/String'](data='x' * 40), 'std_msgs/msg/String')
        for i in range(40):
            w.write('/x', 1000 + i, msg)
        os.kill(os.getpid(), 9)
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=60)
    assert proc.returncode == -9, proc.stderr.decode()
    assert (path / RECORDING_DIR).is_dir() and any(p.suffix == ".mcap" for p in path.iterdir())
    assert not (path / "metadata.yaml").exists()
    before = snapshot(path)
    assert main(["bag", "info", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no metadata.yaml" in err and "interrupted recording" in err
    assert snapshot(path) == before
    from rosbags.rosbag2 import Reader

    with pytest.raises(FileNotFoundError):
        Reader(path)


# ------------------------------------------------------------------------------------------ bad bags
def _edit_metadata(bag: Path, edit) -> None:
    doc = yaml.safe_load((bag / "metadata.yaml").read_text())
    edit(doc["rosbag2_bagfile_information"])
    (bag / "metadata.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))


def _storage_file(bag: Path) -> Path:
    return next(p for p in sorted(bag.iterdir()) if p.suffix in (".mcap", ".db3"))


def _truncate(bag: Path, keep: float = 0.5) -> None:
    f = _storage_file(bag)
    data = f.read_bytes()
    f.write_bytes(data[: int(len(data) * keep)])


def _sqlite_named_mcap(bag: Path) -> None:
    f = _storage_file(bag)
    f.rename(f.with_suffix(".mcap"))

    def edit(m):
        m["storage_identifier"] = "mcap"
        m["relative_file_paths"] = [f.with_suffix(".mcap").name]
        m["files"][0]["path"] = f.with_suffix(".mcap").name
    _edit_metadata(bag, edit)


def _empty_bag(bag: Path) -> None:
    shutil.rmtree(bag)
    from rosbags.rosbag2 import StoragePlugin, Writer

    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        w.add_connection("/x", STRING, typestore=typestore())


def _more_than_stored(m):
    m["topics_with_message_count"][1]["message_count"] += 1
    m["message_count"] += 1


BAD = {
    # name: (storage of the good bag it starts from, mutation, extra CLI args, what the line says)
    "missing folder": ("mcap", lambda b: shutil.rmtree(b), [], "does not exist"),
    "a file, not a folder": ("mcap", lambda b: (shutil.rmtree(b), b.write_text("x")), [], "is a file"),
    "no metadata": ("mcap", lambda b: (b / "metadata.yaml").unlink(), [], "no metadata.yaml"),
    "metadata not yaml": ("mcap", lambda b: (b / "metadata.yaml").write_text("rosbag2_bagfile_information: [x\n"),
                          [], "not valid YAML"),
    "metadata binary": ("sqlite3", lambda b: (b / "metadata.yaml").write_bytes(b"\xff\xfe\x00\x13garbage"), [],
                        "not UTF-8"),
    "metadata of something else": ("mcap", lambda b: (b / "metadata.yaml").write_text("hello: world\n"), [],
                                   "no rosbag2_bagfile_information"),
    "metadata field type": ("mcap", lambda b: _edit_metadata(b, lambda m: m.update(message_count="many")), [],
                            "message_count must be int"),
    "metadata field missing": ("sqlite3", lambda b: _edit_metadata(b, lambda m: m.pop("relative_file_paths")), [],
                               "relative_file_paths is missing"),
    "newer metadata version": ("mcap", lambda b: _edit_metadata(b, lambda m: m.update(version=10)), [], "newer"),
    "storage file missing": ("mcap", lambda b: _storage_file(b).unlink(), [], "is missing"),
    "storage file empty": ("sqlite3", lambda b: _storage_file(b).write_bytes(b""), [], "empty storage file"),
    "truncated mcap": ("mcap", _truncate, [], "truncated or corrupt"),
    "truncated mcap tail": ("mcap", lambda b: _truncate(b, 0.97), [], "truncated or corrupt"),
    "truncated sqlite3": ("sqlite3", _truncate, [], "truncated or corrupt"),
    "fewer messages than metadata": ("sqlite3", lambda b: _edit_metadata(b, _more_than_stored), [],
                                     "truncated or altered"),
    "unknown message type": ("mcap", lambda b: _edit_metadata(b, lambda m: m["topics_with_message_count"][0][
        "topic_metadata"].update(type="dechoi_test_msgs/msg/Nope")), [], "unknown message type"),
    "empty bag": ("mcap", _empty_bag, [], "empty bag"),
    "sqlite3 file named .mcap": ("sqlite3", _sqlite_named_mcap, [], "wrong storage"),
    "mcap file called sqlite3": ("mcap", lambda b: _edit_metadata(b, lambda m: m.update(
        storage_identifier="sqlite3")), [], "wrong storage"),
    "storage not asked for": ("mcap", lambda b: None, ["--storage", "sqlite3"], "wrong storage"),
    "unsupported storage": ("mcap", lambda b: _edit_metadata(b, lambda m: m.update(storage_identifier="bagfs")),
                            [], "not supported"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_bag_is_one_line_exit_2_and_untouched(bags, tmp_path, capsys, case):
    storage, mutate, extra, says = BAD[case]
    bag = tmp_path / "bag"
    shutil.copytree(bags[storage], bag)
    mutate(bag)
    before = snapshot(bag)
    for verb in ("info", "play"):
        assert main(["bag", verb, str(bag), *extra]) == 2, verb
        out, err = capsys.readouterr()
        assert out == "" and err.count("\n") == 1, (verb, out, err)
        assert err.startswith("dechoi bag: error: ") and says in err, (verb, err)
    assert snapshot(bag) == before
