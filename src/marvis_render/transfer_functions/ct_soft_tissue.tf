# CT, soft tissue: faint skin context, muscle and fat tinted, bone light.
name ct_soft_tissue
units absolute
iso 0
unit_distance 1.0
point -1000 0 0 0 0
point -600 0.8 0.5 0.4 0
point -400 0.85 0.6 0.5 0.02
point -100 0.9 0.8 0.4 0.05
point 40 0.8 0.25 0.2 0.25
point 150 0.9 0.5 0.4 0.3
point 400 1 1 0.9 0.8
point 3000 1 1 1 0.9
