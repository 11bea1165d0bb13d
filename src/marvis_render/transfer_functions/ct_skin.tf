# CT, skin surface: opaque skin-coloured shell at the air/skin boundary (Hounsfield units).
name ct_skin
units absolute
iso -500
unit_distance 1.0
point -1000 0 0 0 0
point -600 0.85 0.55 0.45 0
point -400 0.95 0.75 0.65 0.6
point 200 0.95 0.8 0.7 0.8
point 400 1 1 0.95 0.9
point 3000 1 1 1 0.9
