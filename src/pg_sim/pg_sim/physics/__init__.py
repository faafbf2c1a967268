"""The physics check of a design in MuJoCo (no ROS): the scene of one design record (:mod:`.design`,
:mod:`.scene`, :mod:`.decompose`), the paper's pickup trials and post-grasp roll/tilt tests
(:mod:`.protocol`) and the ``physics`` block they write into the record (:mod:`.record_io`)."""
