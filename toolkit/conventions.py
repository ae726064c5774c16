"""The toolkit's conventions, written once.

Every array inside the toolkit follows these; IO modules convert at their
border and nowhere else. ``docs/conventions.md`` explains each one.
"""
from __future__ import annotations

#: Length unit of every position and translation: meters.
LINEAR_UNIT = "m"
METERS_PER_UNIT = 1.0

#: Up axis (+Y), forward axis the figure faces (+Z); right-handed, so the
#: figure's left side is +X.
UP_AXIS = "Y"
FORWARD_AXIS = "+Z"
LEFT_AXIS = "+X"
HANDEDNESS = "right"

#: Matrices multiply column vectors: ``p_world = M @ p_local``; a 4x4 array is
#: indexed ``[row, column]`` with the translation in ``M[:3, 3]``.
MATRIX_LAYOUT = "column-vector"

#: Quaternions are stored scalar-last, ``(x, y, z, w)``, as in glTF and
#: ``scipy.spatial.transform.Rotation.as_quat()``.
QUATERNION_ORDER = "xyzw"

#: Euler angles are stored as ``(rx, ry, rz)`` in radians inside the toolkit
#: (degrees only in track files). The order string names the matrix product
#: left to right: ``"ZYX"`` means ``R = Rz @ Ry @ Rx`` (the paper's eq. 3), so X
#: is applied first. This is scipy's intrinsic ``from_euler("ZYX", [rz, ry, rx])``.
EULER_ORDER = "ZYX"
EULER_ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")

#: Time is in seconds; frame ``j`` of a clip played at ``v`` fps is at ``j / v``.
TIME_UNIT = "s"
DEFAULT_FPS = 25.0
MIN_VIDEO_FPS = 24.0
MAX_VIDEO_FPS = 30.0

#: Joints are stored parents-first: ``parents[i] < i``, the root's parent is -1.
ROOT_PARENT = -1

#: One Poser native unit (PNU) is 8.6 feet.
POSER_UNIT_METERS = 2.62128

#: Skinning methods (UsdSkel's ``skinningMethod``: ``classicLinear`` and ``dualQuaternion``).
#: glTF has linear blend skinning only.
LINEAR_BLEND_SKINNING = "linear"
DUAL_QUATERNION_SKINNING = "dual_quaternion"
SKINNING_METHODS = (LINEAR_BLEND_SKINNING, DUAL_QUATERNION_SKINNING)
