"""The sizes and ranges every request is held to: plain numbers, shared by the request models (schemas/common.py,
schemas/requests.py) and the request reader (schemas/request_reader.py), which must not load pydantic to read them.
"""

#: Hard caps that bound the work of any single request before settings-based limits apply.
MAX_NAME_LENGTH = 64
MAX_CONTACTS = 1000
MAX_FINGERS = 128
MAX_JOINTS_PER_FINGER = 32
MAX_MATRIX_COLUMNS = 3000  # n <= 6 * MAX_CONTACTS / 2: plenty for any hand

#: The supported ranges (answers inside them are right; outside them a 422 names the field and the bound).
MAX_COORDINATE = 1e3  # [m] positions and points, |x| <= 1 km
LENGTH_RANGE = (1e-6, 1e3)  # [m] contact sizes, torsional friction lengths, torque scale
MAX_DIRECTION_ENTRY = 1e6  # normals, axes, directions: any non-zero length up to this
MAX_FORCE = 1e7  # [N] loads, normal-force bounds, margins
MAX_MOMENT = 1e10  # [N·m] moment loads, torque limits
STIFFNESS_RANGE = (1e-6, 1e12)  # [N/m, N·m/rad]
MAX_MATRIX_ENTRY = 1e6  # raw W, J and S entries
MAX_JOINT_POSITION = 1e3  # [rad or m]
