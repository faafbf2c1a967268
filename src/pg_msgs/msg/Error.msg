# Why a request failed. code 0 (OK) means success; message says what was wrong, for a person.
# The constants equal pg_core.errors.ErrorCode (a test keeps them equal).
uint16 OK = 0
uint16 EMPTY_MESH = 1
uint16 NOT_A_MESH = 2
uint16 NONFINITE_VERTICES = 3
uint16 DEGENERATE_MESH = 4
uint16 NOT_WATERTIGHT = 5
uint16 MULTIPLE_BODIES = 6
uint16 SIZE_OUT_OF_RANGE = 7
uint16 UNITS_SUSPECT = 8
uint16 FILE_NOT_FOUND = 9
uint16 BAD_POSE = 10
uint16 BELOW_FLOOR = 11
uint16 BAD_PARAMETER = 12
uint16 UNREACHABLE_POSE = 13
uint16 OUTPUT_DIR_NOT_A_RECORD = 14  # the output folder holds what no design record of ours wrote
uint16 PATH_NOT_ALLOWED = 15  # a mesh file or output folder outside the node's allowed roots
uint16 BAD_CONTACTS = 16  # the given contacts are not three distinct points on the object's surface
uint16 NO_STABLE_CANDIDATE = 20
uint16 NO_REACHABLE_CANDIDATE = 21
uint16 NO_TRAJECTORY = 30
uint16 ARM_COLLISION = 31
uint16 TOPOLOGY_FAILED = 40
uint16 DOMAIN_TOO_LARGE = 41
uint16 VERIFICATION_FAILED = 50
uint16 PICKUP_FAILED = 51  # in the physics check the design did not pick the object up as placed
uint16 ROBOT_STATE_UNKNOWN = 60
uint16 ROBOT_STATE_STALE = 61
uint16 START_STATE_MISMATCH = 62
uint16 CONTROLLER_INACTIVE = 63  # nothing subscribes to the mode's command topic
uint16 PICK_NOT_SETTLED = 64  # the arm did not reach a rest point or the pick's end in time
uint16 NODE_LOST = 70  # a stage's node died (or was restarted) while it held the request, and the retry too
uint16 CANCELED = 90
uint16 INTERNAL = 99

uint16 code
string message
