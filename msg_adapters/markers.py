"""An Interaction -> visualization_msgs/MarkerArray for RViz: paths, skeletons at key frames, the object.

Namespaces (``ns``) a display can toggle: ``paths`` (the pelvis path blue, the
object centroid path orange, LINE_STRIP), ``skeleton`` (LINE_LIST bones at key
frames, fading from light to dark), ``object`` (TRIANGLE_LIST of the object's
mesh at the first and the last frame) and ``now`` (skeleton and object of one
frame, for the node to update while a motion streams). All in the request's frame.
"""
from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from dechoi_ros.body.skeleton import PARENTS
from msg_adapters.stamps import make_header

BONES = [(j, p) for j, p in enumerate(PARENTS) if p >= 0]


def _points(xyz: np.ndarray) -> list[Point]:
    return [Point(x=float(a), y=float(b), z=float(c)) for a, b, c in np.asarray(xyz, np.float64).reshape(-1, 3)]


def _marker(ns: str, mid: int, kind: int, header, rgba, scale: float = 0.02) -> Marker:
    m = Marker(header=header, ns=ns, id=mid, type=kind, action=Marker.ADD)
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = scale
    if kind == Marker.TRIANGLE_LIST:
        m.scale.x = m.scale.y = m.scale.z = 1.0
    m.color = ColorRGBA(r=float(rgba[0]), g=float(rgba[1]), b=float(rgba[2]), a=float(rgba[3]))
    return m


def skeleton_marker(joints: np.ndarray, header, ns: str = "now", mid: int = 0, rgba=(0.2, 0.2, 0.25, 1.0)) -> Marker:
    """LINE_LIST of the 23 bones of one frame's (24, 3) joints."""
    m = _marker(ns, mid, Marker.LINE_LIST, header, rgba, 0.03)
    m.points = _points(np.asarray(joints)[np.asarray(BONES).reshape(-1)])
    return m


def object_marker(vertices: np.ndarray, faces: np.ndarray, rotation: np.ndarray, translation: np.ndarray, header,
                  ns: str = "now", mid: int = 1, rgba=(0.85, 0.55, 0.2, 0.9)) -> Marker:
    """TRIANGLE_LIST of the object mesh posed by ``rotation`` @ v + ``translation``."""
    m = _marker(ns, mid, Marker.TRIANGLE_LIST, header, rgba)
    world = np.asarray(vertices, np.float64) @ np.asarray(rotation, np.float64).T + np.asarray(translation, np.float64)
    m.points = _points(world[np.asarray(faces).reshape(-1)])
    return m


def interaction_markers(item, frame_id: str, stamp=None, key_frames: int = 5) -> MarkerArray:
    """Paths, key-frame skeletons and the object at the first and last frame of ``item``."""
    header = make_header(frame_id, stamp)
    out = MarkerArray()
    clear = Marker(header=header, action=Marker.DELETEALL)
    out.markers.append(clear)
    human = _marker("paths", 0, Marker.LINE_STRIP, header, (0.2, 0.4, 0.9, 1.0))
    human.points = _points(item.joints[:, 0])
    obj = _marker("paths", 1, Marker.LINE_STRIP, header, (0.95, 0.55, 0.1, 1.0))
    obj.points = _points(item.object_centroids())
    out.markers += [human, obj]
    frames = np.unique(np.linspace(0, item.num_frames - 1, max(2, key_frames)).round().astype(int))
    for i, f in enumerate(frames):
        shade = 0.75 - 0.55 * i / max(1, len(frames) - 1)
        out.markers.append(skeleton_marker(item.joints[f], header, "skeleton", i, (shade, shade, shade + 0.05, 1.0)))
    for i, f in enumerate((0, item.num_frames - 1)):
        out.markers.append(object_marker(item.obj_vertices, item.obj_faces, item.obj_rot[f], item.obj_trans[f], header,
                                         "object", i, (0.85, 0.55, 0.2, 0.35 if i == 0 else 0.9)))
    return out
