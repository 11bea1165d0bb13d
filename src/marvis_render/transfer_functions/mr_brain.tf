# MRI (T1): scalp faint, white and grey matter visible behind it.
name mr_brain
units relative
iso 0.3
unit_distance 1.0
point 0 0 0 0 0
point 0.1 0.9 0.65 0.55 0
point 0.16 0.95 0.75 0.65 0.03
point 0.25 0.6 0.6 0.7 0.02
point 0.35 0.9 0.7 0.7 0.3
point 0.5 1 0.95 0.9 0.6
point 1 1 1 1 0.8
