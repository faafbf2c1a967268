# The object to grasp and where it is.
# Either mesh (inline; vertices in `units`) or mesh_path (a file the node can read: STL/OBJ/PLY/OFF/GLB).
shape_msgs/Mesh mesh
string mesh_path
# Unit of the vertices: "m", "cm", "mm", "in", or "" / "auto" (metres; millimetre-sized input is refused).
string units
# Axis that points up in the file: "z" (default when empty) or "y".
string up
# has_pose false: the default placement (lowest point on the floor, centred on the flange axis, nearest
# face `scene.standoff` in front of the flange). true: pose_in_base = T_base_object (base_link frame, m).
bool has_pose
geometry_msgs/Pose pose_in_base
# Pick the most stable resting orientation before placing (ignored when has_pose).
bool rest_pose
# Grasp with the tool axis pointing down instead of forward.
bool grasp_down
# A grasp given by hand: exactly three points on the object's surface, in the mesh's own frame and unit (as
# its vertices, before `up` and the placement); the normals are taken from the mesh. Empty: the contacts
# are sampled.
geometry_msgs/Point[] contacts
