# CT, bone: soft tissue transparent, bone from about 250 HU opaque white.
name ct_bone
units absolute
iso 300
unit_distance 1.0
point -1000 0 0 0 0
point 150 0.9 0.8 0.6 0
point 300 0.95 0.9 0.8 0.4
point 700 1 1 0.95 0.9
point 3000 1 1 1 0.95
