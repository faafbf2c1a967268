# The printable gripper. mesh: FLANGE frame (tool0), METRES. The STL files are in MILLIMETRES.
shape_msgs/Mesh mesh
string stl_path
string pads_stl_path
string threemf_path
# The same files' bytes, for a client on another host (where the paths mean nothing). A goal without an
# output_dir gets only these: the server's own temporary folder is removed once they are read.
uint8[] stl
uint8[] pads_stl
uint8[] threemf
# kilograms, cubic metres, metres
float64 mass
float64 volume
float64 voxel_size
# Bounding box of the body in the flange frame, metres.
geometry_msgs/Vector3 bbox_min
geometry_msgs/Vector3 bbox_max
