# MRI (T1), skin surface. Relative units: fractions of the volume's [min, max]; the skin of
# chris_t1 (uint8) lies near 40 of 255.
name mr_skin
units relative
iso 0.16
unit_distance 1.0
point 0 0 0 0 0
point 0.1 0.9 0.65 0.55 0
point 0.16 0.95 0.75 0.65 0.7
point 1 1 0.9 0.85 0.9
